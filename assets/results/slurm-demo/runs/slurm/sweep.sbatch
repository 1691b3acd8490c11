#!/bin/bash
# Written by `risc sweep /tmp/slurm-demo/slurm-demo.toml --slurm` (risc 0.1.0 (2dbd3d366e34-dirty)): task i of the array runs RUNS[i].
#SBATCH --job-name=risc-slurm-demo
#SBATCH --array=0-7
#SBATCH --chdir=/tmp/slurm-demo
#SBATCH --output=/tmp/slurm-demo/runs/sweeps/slurm-demo/slurm/%A_%a.out
#SBATCH --open-mode=append
#SBATCH --requeue
#SBATCH --signal=B:USR1@120
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=1
#SBATCH --time=30:00
#SBATCH --mem=500M
set -u
RISC='/tmp/slurm-demo/bin/risc'
PLAN='/tmp/slurm-demo/slurm-demo.toml'
OUT='/tmp/slurm-demo/runs/sweeps/slurm-demo'
RUNS=(
  'four-rooms-risc-paper-s0'
  'four-rooms-risc-paper-s1'
  'four-rooms-rc-paper-s0'
  'four-rooms-rc-paper-s1'
  'four-rooms-fbrl-paper-s0'
  'four-rooms-fbrl-paper-s1'
  'four-rooms-naive-paper-s0'
  'four-rooms-naive-paper-s1'
)
run=${RUNS[$SLURM_ARRAY_TASK_ID]}
dir=$OUT/$run
mkdir -p "$dir"
log=$dir/slurm.log
echo "== $(date '+%F %T') job ${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID} restart ${SLURM_RESTART_COUNT:-0} on $(hostname)" >>"$log"
# The run is this shell's child, so that the shell can pass signals on and record its exit
# status. TERM (preemption, scancel, scontrol requeue) is forwarded; USR1, which Slurm sends
# before the time limit, is forwarded as TERM too, and the task then requeues itself. Either
# way `risc train` writes a checkpoint and exits with 130, and the next attempt resumes.
"$RISC" sweep-task "$PLAN" --run "$run" >>"$log" 2>&1 </dev/null &
child=$!
trapped=0
requeue=0
trap 'trapped=1; kill -TERM "$child" 2>/dev/null' TERM
trap 'trapped=1; requeue=1; kill -TERM "$child" 2>/dev/null' USR1
rc=
while :; do
  trapped=0
  wait "$child"
  s=$?
  # 127: an earlier wait already returned the child's status (a trap ran just after it).
  if [ "$s" -eq 127 ] && [ -n "$rc" ]; then break; fi
  rc=$s
  [ "$trapped" = 1 ] || break
done
echo "== $(date '+%F %T') exit $rc" >>"$log"
# 75: another live process holds the run directory; its exit status is the one to keep.
[ "$rc" -eq 75 ] || echo "$rc" >"$dir/slurm.exit"
if [ "$requeue" = 1 ] && [ "$rc" -eq 130 ]; then
  echo "== requeued before the time limit" >>"$log"
  scontrol requeue "${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}"
fi
case $rc in 0|75) exit 0 ;; *) exit "$rc" ;; esac
