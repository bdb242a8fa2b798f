#!/usr/bin/env bash
# A one-node Slurm cluster on this machine, for the cluster tests (docs/cluster.md, "A cluster
# on one machine"): munged, slurmctld and slurmd, as root, with a slurm.conf written here.
#
#     sudo scripts/slurm-local.sh up      # install slurm-wlm and munge if needed, start, wait
#     sudo scripts/slurm-local.sh status  # sinfo
#     sudo scripts/slurm-local.sh down    # stop the daemons (the packages stay)
#
# The node is this machine (its short host name), with all its cores and 90 % of its memory,
# in one partition `debug`. Process tracking by /proc (proctrack/linuxproc) and no task
# binding (task/none), so no cgroups are needed; no accounting database (no sacct history).
set -euo pipefail

CONF_DIR=/etc/slurm
STATE=/var/spool/slurmctld
SPOOL=/var/spool/slurmd
LOGS=/var/log/slurm
RUN=/run/slurm-local

need_root() {
    if [ "$(id -u)" -ne 0 ]; then
        echo "slurm-local.sh: run as root (it installs packages and starts daemons)" >&2
        exit 2
    fi
}

install() {
    if command -v slurmctld >/dev/null && command -v slurmd >/dev/null && command -v munged >/dev/null \
        && command -v sbatch >/dev/null; then
        return
    fi
    echo "installing slurm-wlm and munge (Debian packages) …" >&2
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge >/dev/null
}

write_conf() {
    local host cpus mem
    host=$(hostname -s)
    cpus=$(nproc)
    mem=$(awk '/MemTotal/ { printf "%d", $2 / 1024 * 0.9 }' /proc/meminfo)
    mkdir -p "$CONF_DIR" "$STATE" "$SPOOL" "$LOGS" "$RUN"
    cat >"$CONF_DIR/slurm.conf" <<EOF
# Written by vspec's scripts/slurm-local.sh: a one-node test cluster.
ClusterName=vspec-local
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
MpiDefault=none
ReturnToService=2
StateSaveLocation=$STATE
SlurmdSpoolDir=$SPOOL
SlurmctldPidFile=$RUN/slurmctld.pid
SlurmdPidFile=$RUN/slurmd.pid
SlurmctldLogFile=$LOGS/slurmctld.log
SlurmdLogFile=$LOGS/slurmd.log
SlurmctldTimeout=30
SlurmdTimeout=30
MinJobAge=600
MaxArraySize=1001
KillWait=5
NodeName=$host CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
}

start_munge() {
    if pgrep -x munged >/dev/null; then
        return
    fi
    mkdir -p /etc/munge /var/lib/munge /var/log/munge /run/munge
    if [ ! -s /etc/munge/munge.key ]; then
        dd if=/dev/urandom bs=1 count=1024 of=/etc/munge/munge.key status=none
    fi
    chown -R munge:munge /etc/munge /var/lib/munge /var/log/munge /run/munge 2>/dev/null || true
    chmod 0700 /etc/munge
    chmod 0400 /etc/munge/munge.key
    if id munge >/dev/null 2>&1; then
        runuser -u munge -- /usr/sbin/munged
    else
        /usr/sbin/munged --force
    fi
}

wait_for_node() {
    local k
    for k in $(seq 1 60); do
        if sinfo -h -o '%T' 2>/dev/null | grep -qE '^(idle|mixed|allocated)'; then
            return 0
        fi
        sleep 0.5
    done
    echo "slurm-local.sh: the node did not come up in 30 s; see $LOGS/slurmctld.log and $LOGS/slurmd.log" >&2
    sinfo >&2 || true
    return 1
}

up() {
    need_root
    install
    write_conf
    start_munge
    pgrep -x slurmctld >/dev/null || /usr/sbin/slurmctld
    pgrep -x slurmd >/dev/null || /usr/sbin/slurmd
    wait_for_node
    scontrol update nodename="$(hostname -s)" state=resume >/dev/null 2>&1 || true
    sinfo
}

down() {
    need_root
    pkill -x slurmd 2>/dev/null || true
    pkill -x slurmctld 2>/dev/null || true
    for _ in $(seq 1 20); do
        pgrep -x slurmd >/dev/null || pgrep -x slurmctld >/dev/null || break
        sleep 0.25
    done
    echo "slurmctld and slurmd stopped (munged left running)"
}

case "${1:-}" in
    up) up ;;
    down) down ;;
    status) sinfo ;;
    *)
        echo "usage: $0 up|down|status" >&2
        exit 2
        ;;
esac
