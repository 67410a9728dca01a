"""Capture formats: each format's reader and writer together.

>>> from penwalk.formats.jsonfile import loads_json
>>> loads_json('{"fps": 30}', "take.json")
{'fps': 30}

* ``hidrecord``: hid-recorder captures (``.hid``), read and written.
* ``evemu``: evemu-record captures of evdev devices.
* ``librecord``: libinput record captures.
* ``pointerlog``: the pointer log of a browser take (``TAKE.pointer.jsonl``).
* ``guarded``: a capture file written as the take goes, stopped (not raised) by a full disk.
* ``jsonfile``: strict JSON reading and writing, shared by every JSON file penwalk reads.
* ``input_files``: opening the files penwalk reads (regular files only, every failure one clear error).
"""
