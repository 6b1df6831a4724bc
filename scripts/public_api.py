#!/usr/bin/env python3
"""Renders a crate's public API from rustdoc's JSON output as sorted text lines, one item a line.

    scripts/public_api.py TARGET/doc/CRATE.json > API.txt

Each line is a public item reachable from the crate root: modules, functions (with their
signatures), structs and their public fields, enums and their variants, traits, constants,
type aliases, re-exports, inherent methods and the traits each type implements (derived ones
included; blanket and auto-trait impls left out). The text is stable across builds of the same
source, so a diff against a committed snapshot shows every change of the public API. Used by
`scripts/check-public-api`; no third-party modules.
"""

import json
import sys


def load(path):
    with open(path, encoding="utf-8") as f:
        return json.load(f)


class Renderer:
    def __init__(self, doc):
        self.doc = doc
        self.index = doc["index"]
        self.lines = set()

    def item(self, id_):
        return self.index.get(str(id_))

    # ---- types ---------------------------------------------------------------------------
    def generic_args(self, args):
        if not args:
            return ""
        if "angle_bracketed" in args:
            ab = args["angle_bracketed"]
            parts = []
            for a in ab.get("args", []):
                if "type" in a:
                    parts.append(self.ty(a["type"]))
                elif "lifetime" in a:
                    parts.append(a["lifetime"])
                elif "const" in a:
                    parts.append(str(a["const"].get("expr", "_")))
                else:
                    parts.append("_")
            for c in ab.get("constraints", []):
                binding = c.get("binding", {})
                if "equality" in binding:
                    eq = binding["equality"]
                    val = self.ty(eq["type"]) if "type" in eq else str(eq)
                    parts.append(f"{c['name']} = {val}")
                else:
                    parts.append(c["name"])
            return "<" + ", ".join(parts) + ">" if parts else ""
        if "parenthesized" in args:
            p = args["parenthesized"]
            out = "(" + ", ".join(self.ty(t) for t in p.get("inputs", [])) + ")"
            if p.get("output"):
                out += " -> " + self.ty(p["output"])
            return out
        return ""

    def bounds(self, bounds):
        out = []
        for b in bounds or []:
            if "trait_bound" in b:
                tr = b["trait_bound"]["trait"]
                out.append(tr["path"] + self.generic_args(tr.get("args")))
            elif "outlives" in b:
                out.append(b["outlives"])
            else:
                out.append("?")
        return " + ".join(out)

    def ty(self, t):
        if t is None:
            return "()"
        if "primitive" in t:
            return t["primitive"]
        if "generic" in t:
            return t["generic"]
        if "resolved_path" in t:
            p = t["resolved_path"]
            return p["path"] + self.generic_args(p.get("args"))
        if "borrowed_ref" in t:
            r = t["borrowed_ref"]
            lt = (r["lifetime"] + " ") if r.get("lifetime") else ""
            mut = "mut " if r.get("is_mutable") else ""
            return f"&{lt}{mut}{self.ty(r['type'])}"
        if "raw_pointer" in t:
            r = t["raw_pointer"]
            return ("*mut " if r.get("is_mutable") else "*const ") + self.ty(r["type"])
        if "slice" in t:
            return f"[{self.ty(t['slice'])}]"
        if "array" in t:
            return f"[{self.ty(t['array']['type'])}; {t['array']['len']}]"
        if "tuple" in t:
            return "(" + ", ".join(self.ty(x) for x in t["tuple"]) + ")"
        if "impl_trait" in t:
            return "impl " + self.bounds(t["impl_trait"])
        if "dyn_trait" in t:
            traits = [p["trait"]["path"] + self.generic_args(p["trait"].get("args"))
                      for p in t["dyn_trait"].get("traits", [])]
            return "dyn " + " + ".join(traits)
        if "qualified_path" in t:
            q = t["qualified_path"]
            tr = q.get("trait")
            trait = (" as " + tr["path"]) if tr else ""
            return f"<{self.ty(q['self_type'])}{trait}>::{q['name']}"
        if "function_pointer" in t:
            sig = t["function_pointer"]["sig"]
            return "fn(" + ", ".join(self.ty(x[1]) for x in sig["inputs"]) + ") -> " + self.ty(sig.get("output"))
        if "infer" in t:
            return "_"
        return json.dumps(t, sort_keys=True)

    def generics(self, g):
        params = []
        for p in (g or {}).get("params", []):
            kind = p.get("kind", {})
            if "lifetime" in kind:
                params.append(p["name"])
            elif "type" in kind:
                b = self.bounds(kind["type"].get("bounds"))
                params.append(p["name"] + (f": {b}" if b else ""))
            elif "const" in kind:
                params.append(f"const {p['name']}: {self.ty(kind['const']['type'])}")
        return "<" + ", ".join(params) + ">" if params else ""

    def signature(self, name, f):
        sig = f["sig"]
        inputs = ", ".join(f"{n}: {self.ty(t)}" if n != "self" else self.ty(t) for n, t in sig["inputs"])
        out = sig.get("output")
        ret = f" -> {self.ty(out)}" if out is not None else ""
        return f"fn {name}{self.generics(f.get('generics'))}({inputs}){ret}"

    # ---- items ---------------------------------------------------------------------------
    def add(self, line):
        self.lines.add(line)

    def impls(self, path, impl_ids):
        for iid in impl_ids:
            imp = self.item(iid)
            if imp is None:
                continue
            inner = imp["inner"]["impl"]
            if inner.get("is_synthetic") or inner.get("blanket_impl") is not None:
                continue
            trait = inner.get("trait")
            if trait is not None:
                self.add(f"impl {trait['path']}{self.generic_args(trait.get('args'))} for {path}")
                continue
            for mid in inner.get("items", []):
                m = self.item(mid)
                if m is None or m.get("visibility") != "public":
                    continue
                kind, body = next(iter(m["inner"].items()))
                if kind == "function":
                    self.add(f"{self.signature(path + '::' + m['name'], body)}")
                elif kind == "assoc_const":
                    self.add(f"const {path}::{m['name']}: {self.ty(body.get('type'))}")

    def module(self, path, mod, seen):
        self.add(f"mod {path}")
        for cid in mod.get("items", []):
            child = self.item(cid)
            if child is None or child.get("visibility") != "public" and "use" not in child["inner"]:
                continue
            self.visit(path, child, seen)

    def visit(self, parent, it, seen):
        kind, body = next(iter(it["inner"].items()))
        name = it.get("name")
        path = (f"{parent}::{name}" if parent else name) if name else parent
        key = (it["id"], path)
        if key in seen:
            return
        seen.add(key)
        if kind == "module":
            self.module(path, body, seen)
        elif kind == "use":
            if it.get("visibility") == "public":
                self.add(f"pub use {body['source']}{' as ' + body['name'] if body['name'] != body['source'].split('::')[-1] else ''} in {parent}")
        elif kind == "function":
            self.add(self.signature(path, body))
        elif kind == "struct":
            self.add(f"struct {path}{self.generics(body.get('generics'))}")
            sk = body["kind"]
            if "plain" in sk:
                for fid in sk["plain"]["fields"]:
                    fl = self.item(fid)
                    if fl and fl.get("visibility") == "public":
                        self.add(f"field {path}.{fl['name']}: {self.ty(fl['inner']['struct_field'])}")
                if sk["plain"].get("has_stripped_fields"):
                    self.add(f"struct {path} has private fields")
            elif "tuple" in sk:
                fields = ["_" if f is None else self.ty(self.item(f)["inner"]["struct_field"]) for f in sk["tuple"]]
                self.add(f"tuple struct {path}({', '.join(fields)})")
            self.impls(path, body.get("impls", []))
        elif kind == "enum":
            self.add(f"enum {path}{self.generics(body.get('generics'))}")
            if body.get("has_stripped_variants"):
                self.add(f"enum {path} has hidden variants")
            for vid in body.get("variants", []):
                v = self.item(vid)
                if v is None:
                    continue
                vk = v["inner"]["variant"]["kind"]
                if vk == "plain" or vk is None:
                    self.add(f"variant {path}::{v['name']}")
                elif "tuple" in vk:
                    fields = ["_" if f is None else self.ty(self.item(f)["inner"]["struct_field"]) for f in vk["tuple"]]
                    self.add(f"variant {path}::{v['name']}({', '.join(fields)})")
                elif "struct" in vk:
                    for fid in vk["struct"]["fields"]:
                        fl = self.item(fid)
                        self.add(f"variant {path}::{v['name']} {{ {fl['name']}: {self.ty(fl['inner']['struct_field'])} }}")
            self.impls(path, body.get("impls", []))
        elif kind == "trait":
            self.add(f"trait {path}{self.generics(body.get('generics'))}")
            for mid in body.get("items", []):
                m = self.item(mid)
                if m and "function" in m["inner"]:
                    self.add(f"trait method {self.signature(path + '::' + m['name'], m['inner']['function'])}")
        elif kind == "constant":
            self.add(f"const {path}: {self.ty(body.get('type'))}")
        elif kind == "static":
            self.add(f"static {path}: {self.ty(body.get('type'))}")
        elif kind == "type_alias":
            self.add(f"type {path} = {self.ty(body.get('type'))}")
        elif kind == "macro":
            self.add(f"macro {path}!")
        else:
            self.add(f"{kind} {path}")

    def render(self):
        root = self.item(self.doc["root"])
        self.visit("", root, set())
        return sorted(self.lines)


def main():
    if len(sys.argv) != 2:
        print(__doc__, file=sys.stderr)
        sys.exit(2)
    doc = load(sys.argv[1])
    for line in Renderer(doc).render():
        print(line)


if __name__ == "__main__":
    main()
