#!/bin/bash
# A one-node, one-CPU Slurm cluster on 127.0.0.1 in $C (private munged, own key and socket).
set -euo pipefail
C=${C:-/tmp/slurm-demo/cluster}
mkdir -p "$C"/{state,spool,log}
chmod 700 "$C"
H=$(hostname -s)
cat >"$C/slurm.conf" <<EOF
ClusterName=demo
SlurmctldHost=$H(127.0.0.1)
SlurmctldPort=6917
SlurmdPort=6918
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$C/munge.sock
StateSaveLocation=$C/state
SlurmdSpoolDir=$C/spool
SlurmctldPidFile=$C/slurmctld.pid
SlurmdPidFile=$C/slurmd.pid
SlurmctldLogFile=$C/log/ctld.log
SlurmdLogFile=$C/log/d.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
ReturnToService=2
JobAcctGatherType=jobacct_gather/none
NodeName=$H NodeAddr=127.0.0.1 CPUs=1 RealMemory=2000 State=UNKNOWN
PartitionName=debug Nodes=$H Default=YES MaxTime=INFINITE State=UP
EOF
[ -f "$C/munge.key" ] || mungekey -c -k "$C/munge.key"
munged --force --socket="$C/munge.sock" --pid-file="$C/munge.pid" --key-file="$C/munge.key" \
  --log-file="$C/log/munged.log" --seed-file="$C/munge.seed"
# niced, so that the runs (children of slurmd) are niced too
nice -n 10 slurmctld -f "$C/slurm.conf"
nice -n 10 slurmd -f "$C/slurm.conf"
