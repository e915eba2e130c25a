#!/bin/sh
# Makes tests/fleet/data/history-v2.sql with the circdiag before series (schema version 2).
set -e
BIN=$1; OUT=$2; W=$(mktemp -d)
i=0
for spec in "mill-1 4 2026-01-05T08:00:00Z" "mill-1 5 2026-02-05T08:00:00Z" "mill-1 6 2026-03-05T08:00:00Z" "lathe-2 3 2026-02-10T09:30:00Z"; do
  set -- $spec
  $BIN simulate --radius 10 --feed 3000 --inject "backlash_x=$2" --seed $((40 + i)) -o $W/c$i.csv > /dev/null
  { echo "# machine: $1"; echo "# time: $3"; cat $W/c$i.csv; } > $W/r$i.csv
  $BIN analyze $W/r$i.csv --effects center,radius,backlash_x --json $W/r$i.json > /dev/null
  i=$((i + 1))
done
$BIN history ingest $W/r0.json $W/r1.json $W/r2.json $W/r3.json --db $W/old.db
/usr/bin/python3 - "$W/old.db" "$OUT" <<'PY'
import sqlite3, sys
c = sqlite3.connect(sys.argv[1])
with open(sys.argv[2], "w") as f:
    f.write("-- A history database of schema version 2 (before series results), made by circdiag at 62a2097\n")
    f.write("-- with tests/fleet/data/make-history-v2.sh; sqlite3's dump (Python's iterdump).\n")
    for line in c.iterdump():
        f.write(line + "\n")
PY
rm -rf $W
