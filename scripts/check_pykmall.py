#!/usr/bin/env python3
"""What pykmall reads of .kmall files mrualign wrote: the fixture of each (every sounding of
every #MRZ listed), as one JSON object {"files": [...]} on standard output, for
tests/suite/kongsberg.rs. Exit status 2 when pykmall is not installed.

Run:  pip install pykmall && python3 scripts/check_pykmall.py FILE.kmall ...
"""
import json
import sys

try:
    from fixtures_kmall import decode
except ImportError as e:
    print(f"pykmall is not installed: {e}", file=sys.stderr)
    sys.exit(2)

json.dump({"files": [decode(p, beams_for=None) for p in sys.argv[1:]]}, sys.stdout)
