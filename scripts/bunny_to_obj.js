// Converts the npm package bunny@1.0.1 (the Stanford bunny, public domain; index.js exports
// `positions` [[x,y,z],...] and 0-based triangle `cells`) into a Wavefront OBJ file.
// Usage: node bunny_to_obj.js <path to the package's index.js> <output.obj>
'use strict';
const fs = require('fs');
const path = require('path');
const [src, out] = process.argv.slice(2);
if (!src || !out) {
  console.error('usage: node bunny_to_obj.js <bunny/index.js> <out.obj>');
  process.exit(2);
}
const bunny = require(path.resolve(src));
const lines = ['# Stanford bunny from npm bunny@1.0.1 (public domain; Stanford 3D Scanning Repository)',
               `# ${bunny.positions.length} vertices, ${bunny.cells.length} triangles, y up, base at y = 0`];
for (const [x, y, z] of bunny.positions) lines.push(`v ${x} ${y} ${z}`);
for (const [a, b, c] of bunny.cells) lines.push(`f ${a + 1} ${b + 1} ${c + 1}`);
fs.mkdirSync(path.dirname(path.resolve(out)), {recursive: true});
const tmp = out + '.tmp';
fs.writeFileSync(tmp, lines.join('\n') + '\n');
fs.renameSync(tmp, out);
// Volume by the divergence theorem, for choosing scales in scenes.
let vol = 0;
for (const [a, b, c] of bunny.cells) {
  const [p, q, r] = [bunny.positions[a], bunny.positions[b], bunny.positions[c]];
  vol += (p[0] * (q[1] * r[2] - q[2] * r[1]) - p[1] * (q[0] * r[2] - q[2] * r[0]) + p[2] * (q[0] * r[1] - q[1] * r[0])) / 6;
}
console.log(`wrote ${out}: ${bunny.positions.length} vertices, ${bunny.cells.length} triangles, volume ${vol.toFixed(3)}`);
