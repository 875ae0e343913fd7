#!/usr/bin/env python3
"""Checks the library's layering: no module cycle, and no module that uses a later layer.

  python3 tools/layers.py        # exits non-zero and names the edges when either fails

Reads `crate::` and `super::` paths in src/ (code only: comments and test modules are
left out; the command line in src/cli is the top and not checked). A folder's mod.rs using
its own children is not an edge. The layers, first to last, as ARCHITECTURE.md has them:
math, projection, world, filter, scene, shading, pipeline, io, scheduler (validation stands
beside them).
"""
import os
import re
import sys

root = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'src')
mods={}
for dp,dn,fn in os.walk(root):
    for f in fn:
        if not f.endswith('.rs'): continue
        p=os.path.join(dp,f)
        rel=p[len(root)+1:-3]
        if rel in ('main',) or rel.startswith('cli'): continue
        parts=rel.split('/')
        if parts[-1]=='mod': parts=parts[:-1]
        if parts==['lib']: continue
        name='::'.join(parts)
        src=open(p).read().split('#[cfg(test)]')[0]
        src='\n'.join(l.split('//')[0] for l in src.splitlines())
        deps=set()
        for m in re.finditer(r'crate::([a-z_]+(?:::[a-z_]+)?)',src): deps.add(m.group(1))
        for m in re.finditer(r'\bsuper::([a-z_]+)',src):
            par='::'.join(parts[:-1]); deps.add((par+'::' if par else '')+m.group(1))
        mods[name]=deps
names=set(mods)
def norm(d):
    ps=d.split('::')
    for k in range(len(ps),0,-1):
        c='::'.join(ps[:k])
        if c in names: return c
g={m:{x for x in (norm(d) for d in ds) if x and x!=m and not x.startswith(m+'::')} for m,ds in mods.items()}
state={};stack=[];cycles=[]
def dfs(u):
    state[u]=1;stack.append(u)
    for v in g[u]:
        if state.get(v)==1: cycles.append(stack[stack.index(v):]+[v])
        elif not state.get(v): dfs(v)
    stack.pop();state[u]=2
for m in sorted(g):
    if not state.get(m): dfs(m)
print(f"{len(mods)} modules; cycles: {cycles or 'none'}")
layers=['math','projection','world','filter','scene','shading','pipeline','io','scheduler']
L=lambda m: layers.index(m.split('::')[0]) if m.split('::')[0] in layers else None
up = [(m, d) for m, ds in g.items() for d in ds if L(m) is not None and L(d) is not None and L(d) > L(m)]
print(f"uses of a later layer: {up or 'none'}")
sys.exit(1 if cycles or up else 0)
