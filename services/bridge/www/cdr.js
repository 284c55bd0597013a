// A small OMG IDL subset parser and XCDR1 decoder for the page: the bridge advertises each
// channel's schema (idl/tsmpc.idl) and its samples' CDR bytes; this reads them as the schema says.
// Subset: modules, constants (skipped: they only bound sequences), structs, enums, annotations
// (ignored), primitive types, bounded strings, sequences and fixed arrays: what the project's IDL uses.
"use strict";

function parseIdl(text) {
  const src = text.replace(/\/\*[\s\S]*?\*\//g, " ").replace(/\/\/[^\n]*/g, " ");
  const toks = src.match(/[A-Za-z_][A-Za-z0-9_]*|\d+|::|[{}<>\[\];,@()=]/g) || [];
  let i = 0;
  const peek = () => toks[i];
  const next = () => toks[i++];
  const expect = (t) => { if (toks[i++] !== t) throw new Error(`IDL: expected ${t} near token ${i}`); };
  const types = {};  // fully qualified name -> {kind: "struct", fields} | {kind: "enum", values}
  function skipAnnotation() {
    next();  // name
    if (peek() === "(") { let depth = 0; do { const t = next(); if (t === "(") depth++; if (t === ")") depth--; } while (depth > 0); }
  }
  function typeSpec() {
    let t = next();
    if (t === "unsigned") { t = "unsigned " + next(); if (peek() === "long") t += " " + next(); }
    else if (t === "long" && peek() === "long") t += " " + next();
    if (t === "string") { if (peek() === "<") { next(); next(); expect(">"); } return { kind: "string" }; }
    if (t === "sequence") {
      expect("<"); const elem = typeSpec(); if (peek() === ",") { next(); next(); } expect(">");
      return { kind: "sequence", elem };
    }
    let name = t;
    while (peek() === "::") { next(); name += "::" + next(); }
    return { kind: "named", name };
  }
  function body(scope) {
    while (i < toks.length && peek() !== "}") {
      const t = next();
      if (t === "@") { skipAnnotation(); continue; }
      if (t === "const") { while (next() !== ";") { /* a constant: a sequence bound, not a type */ } continue; }
      if (t === "module") { const n = next(); expect("{"); body(scope + n + "::"); expect("}"); if (peek() === ";") next(); continue; }
      if (t === "enum") {
        const n = next(); expect("{"); const values = [];
        while (peek() !== "}") { const v = next(); if (v === "@") { skipAnnotation(); continue; } if (v !== ",") values.push(v); }
        expect("}"); expect(";"); types[scope + n] = { kind: "enum", values }; continue;
      }
      if (t === "struct") {
        const n = next(); expect("{"); const fields = [];
        while (peek() !== "}") {
          if (peek() === "@") { next(); skipAnnotation(); continue; }
          const type = typeSpec();
          const name = next(); const dims = [];
          while (peek() === "[") { next(); dims.push(Number(next())); expect("]"); }
          expect(";");
          fields.push({ name, type, dims, scope });
        }
        expect("}"); expect(";"); types[scope + n] = { kind: "struct", fields }; continue;
      }
      throw new Error(`IDL: unexpected ${t}`);
    }
  }
  body("");
  return types;
}

const PRIM = {
  "boolean": [1, (v, o) => v.getUint8(o) !== 0], "octet": [1, (v, o) => v.getUint8(o)], "char": [1, (v, o) => v.getInt8(o)],
  "short": [2, (v, o) => v.getInt16(o, true)], "unsigned short": [2, (v, o) => v.getUint16(o, true)],
  "long": [4, (v, o) => v.getInt32(o, true)], "unsigned long": [4, (v, o) => v.getUint32(o, true)],
  "float": [4, (v, o) => v.getFloat32(o, true)], "double": [8, (v, o) => v.getFloat64(o, true)],
  "long long": [8, (v, o) => Number(v.getBigInt64(o, true))], "unsigned long long": [8, (v, o) => Number(v.getBigUint64(o, true))],
};

// Decodes one sample (encapsulation header included; little-endian CDR, XCDR1) of type `name`.
function decodeCdr(types, name, bytes) {
  const view = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  if (view.getUint8(1) !== 0x01) throw new Error(`CDR: encapsulation ${view.getUint8(0)},${view.getUint8(1)} is not little-endian CDR`);
  const base = 4;
  let pos = base;
  const align = (n) => { pos += (n - ((pos - base) % n)) % n; };
  const resolve = (typeName, scope) => {
    for (let s = scope; ; s = s.replace(/[A-Za-z0-9_]+::$/, "")) {
      if (types[s + typeName]) return types[s + typeName];
      if (s === "") break;
    }
    throw new Error(`CDR: unknown type ${typeName}`);
  };
  function one(type, scope) {
    if (type.kind === "string") {
      align(4); const n = view.getUint32(pos, true); pos += 4;
      const s = new TextDecoder().decode(bytes.subarray(pos, pos + Math.max(0, n - 1))); pos += n; return s;
    }
    if (type.kind === "sequence") {
      align(4); const n = view.getUint32(pos, true); pos += 4;
      const out = []; for (let k = 0; k < n; k++) out.push(one(type.elem, scope)); return out;
    }
    const p = PRIM[type.name];
    if (p) { align(p[0]); const v = p[1](view, pos); pos += p[0]; return v; }
    const t = resolve(type.name, scope);
    if (t.kind === "enum") { align(4); const v = view.getUint32(pos, true); pos += 4; return t.values[v] ?? v; }
    const obj = {};
    for (const f of t.fields) {
      if (f.dims.length === 0) { obj[f.name] = one(f.type, f.scope); continue; }
      const count = f.dims.reduce((a, b) => a * b, 1);
      const arr = []; for (let k = 0; k < count; k++) arr.push(one(f.type, f.scope));
      obj[f.name] = arr;
    }
    return obj;
  }
  const scope = name.replace(/[A-Za-z0-9_]+$/, "");
  return one({ kind: "named", name: name.slice(scope.length) }, scope);
}
