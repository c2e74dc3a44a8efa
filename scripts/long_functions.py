#!/usr/bin/env python3
"""Lists the functions under src/ longer than 80 lines (from `fn` to its closing brace), longest first, and their count: python3 scripts/long_functions.py"""
import re, glob, sys
out=[]
for f in glob.glob('src/**/*.rs', recursive=True):
    lines=open(f).read().split('\n')
    for i,l in enumerate(lines):
        m=re.match(r'^(\s*)(pub(\([a-z]+\))? )?(const )?fn (\w+)', l)
        if m and not l.rstrip().endswith(';'):
            indent=m.group(1); j=i+1
            while j < len(lines) and not (lines[j].startswith(indent+'}') and len(lines[j].rstrip())==len(indent)+1): j+=1
            if j-i+1>80: out.append((j-i+1,f,m.group(5),i+1))
for n,f,name,l in sorted(out,reverse=True): print(n,f,name,l)
print(len(out))
