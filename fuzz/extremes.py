#!/usr/bin/env python3
"""Writes variants of YAML files with one number at a time replaced by an extreme value, for a
fuzz target to run once each (what random mutation rarely reaches: every key at its edges).

  python3 fuzz/extremes.py OUT_DIR share/scenarios/*.yaml
  for f in OUT_DIR/*.yaml; do build-fuzz/fuzz/fuzz_scenario -rss_limit_mb=2048 -timeout=10 "$f" || echo "$f"; done

Session 33 ran it over the built-in scenarios (3,330 variants) and fixed what it found
(docs/simulator.md, the ranges table)."""
import os
import re
import sys

EXTREMES = ['0', '-1', '1e-300', '1e300', '1e9', '2147483647', '-2147483648', '0.000001', '100000']
NUMBER = re.compile(r'(?<![\w.])-?\d+(\.\d+)?(e-?\d+)?(?![\w.])')

def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    out = sys.argv[1]
    os.makedirs(out, exist_ok=True)
    n = 0
    for path in sys.argv[2:]:
        text = open(path).read()
        stem = os.path.splitext(os.path.basename(path))[0]
        for m in NUMBER.finditer(text):
            for v in EXTREMES:
                with open(os.path.join(out, f'{stem}_{m.start()}_{v}.yaml'), 'w') as f:
                    f.write(text[:m.start()] + v + text[m.end():])
                n += 1
    print(f'{n} variants in {out}')

if __name__ == '__main__':
    main()
