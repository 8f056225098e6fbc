#!/usr/bin/env python3
"""No import cycle inside a crate (issue 14): the module-dependency listing of each crate
given, and its cycles; exit 1 when a crate has one. `python3 .ci/modcycles.py crates/*`
(`-v`: print every module's dependencies).

Node: a module (path from the crate root, from the file layout: lib.rs/main.rs root,
x.rs or x/mod.rs = x, x/y.rs = x::y; a main.rs beside a lib.rs is a crate of its own). Edge A -> B when A's file names a path
`crate::B...`, `super::...` or `self::...` resolving to module B (the longest module
prefix), or a `use` of a child module path. Inline `mod tests {}` blocks are skipped
(from `#[cfg(test)]` to the end of the file). Edges between a module and its ancestor or
descendant (re-exports in a parent, `super::*` in a child) are listed but not counted as
cycles; a cycle is between modules neither of which contains the other.
"""
import os, re, sys
def check(root, verbose):
    src = os.path.join(root, 'src')
    mods = {}
    for d, _, fs in os.walk(src):
        for f in fs:
            if not f.endswith('.rs'): continue
            p = os.path.join(d, f)
            rel = os.path.relpath(p, src)[:-3].split(os.sep)
            if rel[-1] == 'mod': rel = rel[:-1]
            if rel == ['main'] and os.path.exists(os.path.join(src, 'lib.rs')):
                continue  # the binary is a crate of its own over the library
            if rel in (['lib'], ['main']): rel = []
            if rel and rel[0] == 'bin': continue
            mods[tuple(rel)] = p
    def resolve(cur, path):
        parts = path.split('::')
        if parts[0] == 'crate': base = []; parts = parts[1:]
        elif parts[0] in ('super', 'self'):
            base = list(cur)
            while parts and parts[0] in ('super', 'self'):
                if parts[0] == 'super': base = base[:-1]
                parts = parts[1:]
        else:
            base = list(cur)
            if tuple(base + parts[:1]) not in mods: return None
        best = None
        full = base + parts
        for i in range(len(base), len(full) + 1):
            if tuple(full[:i]) in mods: best = tuple(full[:i])
        return best
    edges = {}
    for m, p in mods.items():
        text = open(p).read()
        t = text.find('#[cfg(test)]\nmod tests')
        if t < 0: t = re.search(r'#\[cfg\(test\)\]\s*(#\[[^\]]*\]\s*)*mod tests\s*\{', text)
        if t is not None and not isinstance(t, int): t = t.start()
        if t is not None and t >= 0: text = text[:t]
        text = re.sub(r'//[^\n]*', '', text)
        out = set()
        for mm in re.finditer(r'\b((?:crate|super|self)(?:::[A-Za-z_][A-Za-z0-9_]*)+)', text):
            r = resolve(m, mm.group(1))
            if r is not None and r != m: out.add(r)
        for mm in re.finditer(r'\buse\s+([A-Za-z_][A-Za-z0-9_]*(?:::[A-Za-z_][A-Za-z0-9_]*)*)', text):
            r = resolve(m, mm.group(1))
            if r is not None and r != m: out.add(r)
        # use crate::{a, b::C}
        for mm in re.finditer(r'\buse\s+(crate|super|self)::\{([^}]*)\}', text, re.S):
            for item in mm.group(2).split(','):
                item = item.strip().split(' ')[0]
                if not item: continue
                r = resolve(m, mm.group(1) + '::' + item)
                if r is not None and r != m: out.add(r)
        edges[m] = out
    def related(a, b): return a[:len(b)] == b or b[:len(a)] == a
    name = lambda m: '::'.join(m) or '(root)'
    if verbose:
        for m in sorted(mods):
            print(f"{name(m)} -> {', '.join(sorted(name(x) for x in edges[m])) or '-'}")
    # Tarjan SCC on edges between unrelated modules
    g = {m: [x for x in edges[m] if not related(m, x)] for m in mods}
    idx, low, st, on, sccs, c = {}, {}, [], set(), [], [0]
    def sc(v):
        idx[v] = low[v] = c[0]; c[0] += 1; st.append(v); on.add(v)
        for w in g[v]:
            if w not in idx: sc(w); low[v] = min(low[v], low[w])
            elif w in on: low[v] = min(low[v], idx[w])
        if low[v] == idx[v]:
            comp = []
            while True:
                w = st.pop(); on.discard(w); comp.append(w)
                if w == v: break
            sccs.append(comp)
    for v in mods:
        if v not in idx: sc(v)
    cyc = [s for s in sccs if len(s) > 1]
    print(f"{os.path.basename(root)}: {len(mods)} modules, {sum(len(g[m]) for m in mods)} edges between unrelated modules, cycles: {len(cyc)}")
    for s in cyc: print("  cycle:", ', '.join(name(x) for x in s))
    return len(cyc)


if __name__ == "__main__":
    verbose = "-v" in sys.argv[1:]
    roots = [a for a in sys.argv[1:] if a != "-v"]
    sys.setrecursionlimit(10000)
    bad = sum(check(r, verbose) > 0 for r in roots)
    sys.exit(1 if bad else 0)
