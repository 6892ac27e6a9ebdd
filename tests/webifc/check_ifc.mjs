// Open an IFC with web-ifc (the engine of the IFC.js / That Open viewers) and report,
// per element with geometry, its IFC class, triangle count and world bounding box (JSON on stdout).
// Usage: node check_ifc.mjs file.ifc    (after `npm install --no-save web-ifc` in this folder)
import { readFileSync } from "node:fs";
import { createRequire } from "node:module";

const require = createRequire(import.meta.url);
const WebIFC = require("web-ifc");

const path = process.argv[2];
const api = new WebIFC.IfcAPI();
await api.Init();
const model = api.OpenModel(new Uint8Array(readFileSync(path)), { COORDINATE_TO_ORIGIN: false });
if (model < 0) {
  console.error(`${path}: web-ifc could not open the file`);
  process.exit(2);
}
const out = {};
api.StreamAllMeshes(model, (mesh) => {
  const id = mesh.expressID;
  const line = api.GetLine(model, id);
  const entry = (out[id] ??= { type: api.GetNameFromTypeCode(line.type), name: line.Name?.value ?? null,
                               triangles: 0, min: [Infinity, Infinity, Infinity], max: [-Infinity, -Infinity, -Infinity] });
  for (let i = 0; i < mesh.geometries.size(); i++) {
    const pg = mesh.geometries.get(i);
    const geom = api.GetGeometry(model, pg.geometryExpressID);
    const v = api.GetVertexArray(geom.GetVertexData(), geom.GetVertexDataSize());
    const idx = api.GetIndexArray(geom.GetIndexData(), geom.GetIndexDataSize());
    const m = pg.flatTransformation; // column-major 4x4
    for (let k = 0; k < v.length; k += 6) {
      const x = v[k], y = v[k + 1], z = v[k + 2];
      const w = [m[0] * x + m[4] * y + m[8] * z + m[12], m[1] * x + m[5] * y + m[9] * z + m[13],
                 m[2] * x + m[6] * y + m[10] * z + m[14]];
      for (let a = 0; a < 3; a++) {
        entry.min[a] = Math.min(entry.min[a], w[a]);
        entry.max[a] = Math.max(entry.max[a], w[a]);
      }
    }
    entry.triangles += idx.length / 3;
    geom.delete();
  }
});
api.CloseModel(model);
console.log(JSON.stringify(out));
