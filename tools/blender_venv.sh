#!/usr/bin/env bash
# Create the Python venv that runs real Blender (PyPI "bpy") for tests/test_blender_addon.py.
#
# Usage: tools/blender_venv.sh [DIR]     (default DIR: <repo>/.venv-blender)
#
# Why a separate venv: the bpy 5.0.1 wheel is built for CPython 3.11 only and was built
# against NumPy 1.x, so it needs "numpy<2" (the project venv may carry NumPy 2).
# The script is idempotent: an existing venv whose bpy imports at the right version is kept.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
dir="${1:-$here/.venv-blender}"
bpy_version="5.0.1"
# CPython 3.11: $PYTHON311, else python3.11, else python3 when it is 3.11.
py="${PYTHON311:-}"
if [ -z "$py" ]; then
    if command -v python3.11 >/dev/null 2>&1; then
        py=python3.11
    elif python3 -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' 2>/dev/null; then
        py=python3
    else
        py=python3.11
    fi
fi

if [ -x "$dir/bin/python" ] && "$dir/bin/python" -c "import bpy, sys; sys.exit(0 if bpy.app.version_string.startswith('$bpy_version'.rsplit('.',1)[0]) else 1)" >/dev/null 2>&1; then
    echo "blender venv ok: $dir" >&2
    exit 0
fi

if ! command -v "$py" >/dev/null 2>&1; then
    echo "error: $py not found; bpy $bpy_version needs CPython 3.11 (set PYTHON311=/path/to/python3.11)" >&2
    exit 1
fi

"$py" -m venv "$dir"
"$dir/bin/python" -m pip install --quiet --upgrade pip
"$dir/bin/python" -m pip install --quiet "bpy==$bpy_version" "numpy<2"
"$dir/bin/python" -c "import bpy; print('bpy', bpy.app.version_string)"
echo "blender venv created: $dir" >&2
