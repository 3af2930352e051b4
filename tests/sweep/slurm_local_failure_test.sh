#!/usr/bin/env bash
# scripts/slurm-local.sh when a daemon cannot run: `start` fails, names the daemon, shows its own output,
# and leaves nothing running (the daemons it had started are stopped). slurmd is replaced by a stand-in
# that fails the way a slurmd that cannot run does (exit status 1 with a message).
# usage: slurm_local_failure_test.sh SOURCE_DIR
set -euo pipefail
src="$1"
work="$(mktemp -d "${TMPDIR:-/tmp}/dmpc_slurm_fail.XXXXXX")"
trap 'bash "$src/scripts/slurm-local.sh" stop "$work/cluster" || true; rm -rf "$work"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
for v in $(compgen -v SLURM_); do unset "$v"; done
mkdir -p "$work/bin"
cat > "$work/bin/slurmd" <<'STUB'
#!/bin/sh
echo "slurmd: fatal: stand-in slurmd of the test: cannot run here" >&2
exit 1
STUB
chmod +x "$work/bin/slurmd"
set +e
PATH="$work/bin:$PATH:/usr/sbin" bash "$src/scripts/slurm-local.sh" start "$work/cluster" 2 > "$work/out.txt" 2>&1
status=$?
set -e
cat "$work/out.txt"
[ "$status" -ne 0 ] || fail "start succeeded with a slurmd that cannot run"
grep -q "slurmd did not start" "$work/out.txt" || fail "start did not name slurmd"
grep -q "stand-in slurmd of the test" "$work/out.txt" || fail "start did not show the daemon's own message"
for pf in slurmctld.pid slurmd.pid munge/munged.pid; do
  [ ! -f "$work/cluster/$pf" ] || fail "$pf left behind: a daemon may still run"
done
echo "ok: start failed, named slurmd, stopped what it had started"
