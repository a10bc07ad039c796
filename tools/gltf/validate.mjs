// Validate glTF files with the official Khronos validator; prints one JSON report per file.
// Usage: node tools/gltf/validate.mjs FILE.glb [FILE.gltf ...]   (npm install --prefix tools/gltf first)
import { readFileSync } from "node:fs";
import { createRequire } from "node:module";
import path from "node:path";

const require = createRequire(import.meta.url);
const validator = require("gltf-validator");

for (const file of process.argv.slice(2)) {
  const report = await validator.validateBytes(new Uint8Array(readFileSync(file)), {
    uri: path.basename(file),
    maxIssues: 100,
  });
  console.log(JSON.stringify(report));
}
