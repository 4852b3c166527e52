"""Fails where the files of a crate import each other in a circle.

    python3 .ci/import_cycles.py [CRATES_DIR]   (crates by default)

Reads each crate's src/ file by file: its `use` paths and `crate::`/`super::` paths in code (not
comments, not a `#[cfg(test)] mod tests` block) name the files they import from. A path that
reaches only the crate root (a re-export of lib.rs) is not counted, nor is a file's use of a
folder module above it (a child reading its parent's types, which Rust's module tree already
orders). Prints each circle, its files and their edges, and exits 1 if there is one.
"""
import os, re, sys
root = sys.argv[1] if len(sys.argv) > 1 else 'crates'
found = False
def module_files(src):
    files = {}
    for dp, _, fns in os.walk(src):
        for fn in fns:
            if fn.endswith('.rs'):
                p = os.path.join(dp, fn); rel = os.path.relpath(p, src)[:-3]
                parts = rel.split(os.sep)
                if parts[-1] in ('mod', 'lib', 'main'): parts = parts[:-1]
                files[tuple(parts)] = p
    return files
def expand(tree):
    # 'a::b::{c, d::{e}}' -> ['a::b::c', 'a::b::d::e']
    tree = tree.strip()
    m = re.match(r'^([^{]*)\{(.*)\}$', tree, re.S)
    if not m: return [tree]
    prefix, inner = m.group(1), m.group(2)
    parts, depth, cur = [], 0, ''
    for ch in inner:
        if ch == '{': depth += 1
        if ch == '}': depth -= 1
        if ch == ',' and depth == 0: parts.append(cur); cur = ''
        else: cur += ch
    parts.append(cur)
    return [x for p in parts if p.strip() for x in expand(prefix + p.strip())]
for crate in sorted(os.listdir(root)):
    src = os.path.join(root, crate, 'src')
    if not os.path.isdir(src): continue
    files = module_files(src)
    edges = {k: set() for k in files}
    for mod, p in files.items():
        text = '\n'.join(l for l in open(p).read().split('\n') if not l.strip().startswith('//'))
        text = re.split(r'#\[cfg\(test\)\]\s*(?:pub\(crate\) )?mod tests', text)[0]
        here = mod if p.endswith(('mod.rs', 'lib.rs', 'main.rs')) else mod[:-1]
        paths = []
        for u in re.findall(r'\buse\s+([^;]*);', text, re.S): paths += expand(u)
        paths += re.findall(r'\b(crate::[a-z_:]+|super::[a-z_:]+)', text)
        for path in paths:
            segs = [s for s in path.split('::') if s]
            if not segs: continue
            if segs[0] == 'crate': base, segs = (), segs[1:]
            elif segs[0] == 'super':
                base = mod[:-1]; segs = segs[1:]
                while segs and segs[0] == 'super': base = base[:-1]; segs = segs[1:]
            elif segs[0] == 'self': base, segs = here, segs[1:]
            else: base = here
            for n in range(len(segs), -1, -1):
                t = tuple(base) + tuple(segs[:n])
                if t in files:
                    if t != mod and t != () and mod != () and mod[:len(t)] != t: edges[mod].add(t)
                    break
    index, low, stack, on, sccs, i = {}, {}, [], set(), [], [0]
    def strong(v):
        index[v] = low[v] = i[0]; i[0] += 1; stack.append(v); on.add(v)
        for w in edges[v]:
            if w not in index: strong(w); low[v] = min(low[v], low[w])
            elif w in on: low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop(); on.discard(w); comp.append(w)
                if w == v: break
            if len(comp) > 1: sccs.append(comp)
    sys.setrecursionlimit(10000)
    for v in files:
        if v not in index: strong(v)
    for c in sccs:
        found = True
        print(crate, ':', ' '.join('/'.join(m) or 'lib' for m in c))
        for m in c:
            print('   ', '/'.join(m) or 'lib', '->', ', '.join('/'.join(t) or 'lib' for t in edges[m] if t in c))
sys.exit(1 if found else 0)
