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
# `start` with the stand-ins first on PATH: must fail, name slurmd, show its message and leave no pid file behind.
start_must_fail_cleanly() {  # what (for the messages)
  local status
  set +e
  PATH="$work/bin:$PATH:/usr/sbin" bash "$src/scripts/slurm-local.sh" start "$work/cluster" 2 > "$work/out.txt" 2>&1
  status=$?
  set -e
  cat "$work/out.txt"
  [ "$status" -ne 0 ] || fail "start succeeded with a slurmd that cannot run ($1)"
  grep -q "slurmd did not start" "$work/out.txt" || fail "start did not name slurmd ($1)"
  grep -q "stand-in slurmd of the test" "$work/out.txt" || fail "start did not show the daemon's own message ($1)"
  sleep 1.5  # past a slow stand-in's pid write, had it been left running
  for pf in slurmctld.pid slurmd.pid munge/munged.pid; do
    [ ! -f "$work/cluster/$pf" ] || fail "$pf left behind: a daemon may still run ($1)"
  done
}
start_must_fail_cleanly "the real slurmctld"
echo "ok: start failed, named slurmd, stopped what it had started"

# The same with a slurmctld that writes its pid file only a second after it forked (as a loaded machine's does):
# the stop after slurmd's failure must still find and stop it.
cat > "$work/bin/slurmctld" <<'STUB'
#!/bin/sh
pf="$(sed -n 's/^SlurmctldPidFile=//p' "$2")"
sh -c 'sleep 1; echo $$ > "$1"; exec sleep 120' stand-in "$pf" > /dev/null 2>&1 &
exit 0
STUB
chmod +x "$work/bin/slurmctld"
bash "$src/scripts/slurm-local.sh" stop "$work/cluster" > /dev/null 2>&1 || true
rm -rf "$work/cluster"
start_must_fail_cleanly "a slurmctld slow to write its pid file"
pgrep -f 'stand-in .*slurmctld.pid' > /dev/null && fail "the slow slurmctld stand-in is still running"
echo "ok: a slurmctld slow to write its pid file is stopped too"
