// Validate glTF 2.0 files with the Khronos glTF-Validator (npm `gltf-validator`).
//
// Usage: node tests/gltf_validate.mjs FILE...
// Prints one JSON array on stdout: the validator's report object for each file,
// in order (fields `uri`, `issues.numErrors`, `issues.numWarnings`, `issues.messages`, ...).
// External resources (a side-car .bin) are read relative to the file.
// Exit status: 0 when every file could be validated (whatever the report says),
// 2 on bad usage or when the validator itself failed (e.g. unknown file format).
import { readFile } from "node:fs/promises";
import path from "node:path";
import { createRequire } from "node:module";

// The package is CommonJS; load it through require so node resolves ./node_modules
// next to the project (package.json at the repo root lists it).
const require = createRequire(import.meta.url);
const validator = require("gltf-validator");

async function validate(file) {
  const bytes = await readFile(file);
  return validator.validateBytes(new Uint8Array(bytes), {
    uri: path.basename(file),
    maxIssues: 0, // 0 = no limit: report everything
    externalResourceFunction: (uri) =>
      readFile(path.resolve(path.dirname(file), decodeURIComponent(uri))).then((b) => new Uint8Array(b)),
  });
}

const files = process.argv.slice(2);
if (files.length === 0) {
  console.error("usage: node tests/gltf_validate.mjs FILE...");
  process.exit(2);
}
try {
  const reports = [];
  for (const file of files) reports.push(await validate(file));
  console.log(JSON.stringify(reports, null, 1));
} catch (err) {
  console.error(`gltf_validate: ${err}`);
  process.exit(2);
}
