// Usage: node validate.mjs FILE...   Prints one JSON line per file with the
// validator's issue counts; exits 1 if any file has errors or warnings.
import fs from 'node:fs';
import path from 'node:path';
import validator from 'gltf-validator';

let bad = false;
for (const file of process.argv.slice(2)) {
  const data = new Uint8Array(fs.readFileSync(file));
  const dir = path.dirname(file);
  const report = await validator.validateBytes(data, {
    uri: file,
    maxIssues: 100,
    externalResourceFunction: (uri) =>
      new Promise((resolve, reject) => {
        try { resolve(new Uint8Array(fs.readFileSync(path.resolve(dir, decodeURIComponent(uri))))); }
        catch (e) { reject(e.toString()); }
      }),
  });
  const i = report.issues;
  const messages = i.messages.slice(0, 12).filter((m) => m.severity <= 1).map((m) => `${m.code} ${m.pointer ?? ''} ${m.message}`);
  console.log(JSON.stringify({ file, errors: i.numErrors, warnings: i.numWarnings, infos: i.numInfos, messages }));
  if (i.numErrors > 0 || i.numWarnings > 0) bad = true;
}
process.exit(bad ? 1 : 0);
