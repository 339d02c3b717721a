#!/usr/bin/env bash
# A real single-node Slurm cluster on this machine, for trying examples/slurm/campaign.sbatch and
# for tests/campaign_slurm.rs: slurmctld and slurmd on this host, munge for their credentials.
#   examples/slurm/local-cluster.sh start    start it (idempotent), then print `export SLURM_CONF=...`
#   examples/slurm/local-cluster.sh status   what runs, and the node's state
#   examples/slurm/local-cluster.sh stop     stop the daemons this script started
# Everything it writes lives in ${HAC_SLURM_DIR:-/tmp/hac-slurm} (slurm.conf, state, spool, pid and
# log files); /etc/slurm is never read or written. The exceptions are munge's own files
# (/etc/munge/munge.key, /run/munge, /var/lib/munge, /var/log/munge), where munged looks for them.
# The daemons listen on Slurm's default ports (6817, 6818): a system cluster already running on
# this host makes `start` fail, saying so.
# It needs root (slurmd runs the jobs as their submitter and must be able to become them) and
# Debian's slurm-wlm and munge (`HAC_SLURM=1` in ./hac.sh setup installs them).
set -euo pipefail

DIR=${HAC_SLURM_DIR:-/tmp/hac-slurm}
CONF=$DIR/slurm.conf
HOST=$(hostname)
export SLURM_CONF=$CONF

die() {
    echo "local-cluster.sh: $*" >&2
    exit 1
}

# The last lines of a daemon's log, for a failure message.
log_tail() {
    if [ -s "$1" ]; then
        echo "--- last lines of $1:" >&2
        tail -n 20 "$1" >&2
    else
        echo "--- $1 is empty or missing" >&2
    fi
}

# Whether the process a pid file names is alive. A zombie is not: a daemon that died stays one
# until init reaps it, which some container inits do only now and then, and kill -0 succeeds on
# it.
pid_alive() {
    local state
    state=$(awk '/^State:/ {print $2}' "/proc/$1/status" 2>/dev/null) || return 1
    [ -n "$state" ] && [ "$state" != Z ] && [ "$state" != X ]
}
alive() {
    local pid
    [ -f "$1" ] || return 1
    pid=$(cat "$1" 2>/dev/null) || return 1
    [ -n "$pid" ] && pid_alive "$pid"
}

munge_works() {
    munge -n 2>/dev/null | unmunge >/dev/null 2>&1
}

write_conf() {
    local mem_kb mem_mb
    mem_kb=$(awk '/^MemTotal:/ {print $2}' /proc/meminfo)
    # Below MemTotal: slurmd drains a node that reports less memory than it is configured with,
    # and what it measures is a little under MemTotal.
    mem_mb=$((mem_kb / 1024 * 9 / 10))
    mkdir -p "$DIR/state" "$DIR/spool" "$DIR/log"
    local new=$DIR/slurm.conf.new
    cat >"$new" <<CONF
# Written by examples/slurm/local-cluster.sh: a single-node cluster on $HOST.
ClusterName=hac
SlurmctldHost=$HOST
AuthType=auth/munge
# No cgroups: they are often unavailable (containers) and a test cluster does not need them.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SlurmUser=root
SlurmdUser=root
StateSaveLocation=$DIR/state
SlurmdSpoolDir=$DIR/spool
SlurmctldPidFile=$DIR/slurmctld.pid
SlurmdPidFile=$DIR/slurmd.pid
SlurmctldLogFile=$DIR/log/slurmctld.log
SlurmdLogFile=$DIR/log/slurmd.log
# A node that was down (this machine rebooted, slurmd restarted) comes back by itself.
ReturnToService=2
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
NodeName=$HOST CPUs=$(nproc) RealMemory=$mem_mb State=UNKNOWN
PartitionName=debug Nodes=$HOST Default=YES MaxTime=INFINITE State=UP
CONF
    if [ -f "$CONF" ] && cmp -s "$new" "$CONF"; then
        rm -f "$new"
        return 0
    fi
    # A changed configuration (another host name, core count or memory): daemons running on the
    # old one must be restarted to read it.
    mv "$new" "$CONF"
    if alive "$DIR/slurmctld.pid" || alive "$DIR/slurmd.pid"; then
        echo "local-cluster.sh: $CONF changed; restarting the daemons" >&2
        stop_slurm
    fi
}

start_munge() {
    if munge_works; then
        return 0
    fi
    command -v munged >/dev/null 2>&1 || die "munged is not installed (apt-get install munge, or HAC_SLURM=1 ./hac.sh setup)"
    local key=/etc/munge/munge.key
    if [ ! -s "$key" ]; then
        echo "local-cluster.sh: creating $key" >&2
        mkdir -p /etc/munge
        if command -v mungekey >/dev/null 2>&1; then
            mungekey --create --keyfile="$key" --force || die "mungekey could not create $key"
        else
            dd if=/dev/urandom of="$key" bs=1 count=1024 status=none || die "could not write $key"
        fi
    fi
    # munged refuses a key that anyone but its owner can read.
    chown munge:munge "$key"
    chmod 0400 "$key"
    # munged, run as munge, refuses directories and a log file it does not own (a munged once
    # started as root leaves them root's).
    mkdir -p /run/munge /var/lib/munge /var/log/munge
    chown -R munge:munge /run/munge /var/lib/munge /var/log/munge
    chmod 0755 /run/munge
    # A socket or pid file left by a munged that died makes a new one refuse to start.
    if ! pgrep -x munged >/dev/null 2>&1; then
        rm -f /run/munge/munge.socket.2 /run/munge/munged.pid
    fi
    # munge's account has no login shell, hence -s.
    su -s /bin/sh munge -c munged || {
        log_tail /var/log/munge/munged.log
        die "munged did not start"
    }
    touch "$DIR/munged.started"
    local i
    for i in $(seq 50); do
        munge_works && return 0
        sleep 0.1
    done
    log_tail /var/log/munge/munged.log
    die "munged runs but a credential does not round-trip (munge -n | unmunge)"
}

# Start one Slurm daemon (slurmctld or slurmd) unless its pid file names a live process.
start_daemon() {
    local name=$1
    if alive "$DIR/$name.pid"; then
        return 0
    fi
    command -v "$name" >/dev/null 2>&1 || die "$name is not installed (apt-get install slurm-wlm, or HAC_SLURM=1 ./hac.sh setup)"
    "$name" -f "$CONF" || {
        log_tail "$DIR/log/$name.log"
        die "$name -f $CONF failed"
    }
    local i
    for i in $(seq 50); do
        alive "$DIR/$name.pid" && break
        sleep 0.1
    done
    # A daemon writes its pid file before it binds its port: one that cannot (another cluster
    # on this host) exits a moment later.
    for i in $(seq 5); do
        sleep 0.1
        alive "$DIR/$name.pid" || {
            log_tail "$DIR/log/$name.log"
            die "$name exited right after starting"
        }
    done
}

# Both daemons still alive, or a failure with the log of the one that died.
check_daemons() {
    local name
    for name in slurmctld slurmd; do
        alive "$DIR/$name.pid" || {
            log_tail "$DIR/log/$name.log"
            die "$name died"
        }
    done
}

node_state() {
    sinfo -h -n "$HOST" -o %t 2>/dev/null | head -n 1
}

wait_idle() {
    local state="" i resumed=0
    # Bounded: 30 s is far more than a healthy node needs (a second or two).
    for i in $(seq 60); do
        check_daemons
        state=$(node_state)
        case "$state" in
            idle | mix | alloc | comp)
                return 0
                ;;
            down* | drain* | drng* | fail*)
                if [ "$resumed" = 0 ]; then
                    # Down from an earlier run of this cluster (ReturnToService does not lift
                    # every reason); slurmd is up now, so tell slurmctld.
                    scontrol update nodename="$HOST" state=resume >/dev/null 2>&1 || true
                    resumed=1
                fi
                ;;
        esac
        sleep 0.5
    done
    echo "local-cluster.sh: node $HOST is '${state:-unknown}', not idle, after 30 s" >&2
    sinfo -R >&2 || true
    log_tail "$DIR/log/slurmctld.log"
    log_tail "$DIR/log/slurmd.log"
    exit 1
}

stop_slurm() {
    local name pid i
    for name in slurmd slurmctld; do
        if alive "$DIR/$name.pid"; then
            pid=$(cat "$DIR/$name.pid")
            kill "$pid" 2>/dev/null || true
            for i in $(seq 100); do
                pid_alive "$pid" || break
                sleep 0.1
            done
            pid_alive "$pid" && die "$name (pid $pid) did not stop"
        fi
        rm -f "$DIR/$name.pid"
    done
}

start() {
    [ "$(id -u)" -eq 0 ] || die "needs root (slurmd runs jobs as their submitter)"
    mkdir -p "$DIR"
    write_conf
    start_munge
    start_daemon slurmctld
    start_daemon slurmd
    wait_idle
    echo "export SLURM_CONF=$CONF"
}

stop() {
    stop_slurm
    # munged only if this script started it: another Slurm or service may rely on it.
    if [ -f "$DIR/munged.started" ]; then
        local pid
        pid=$(cat /run/munge/munged.pid 2>/dev/null || true)
        if [ -n "$pid" ]; then
            kill "$pid" 2>/dev/null || true
        fi
        rm -f "$DIR/munged.started"
    fi
}

status() {
    local name
    for name in slurmctld slurmd; do
        if alive "$DIR/$name.pid"; then
            echo "$name: running (pid $(cat "$DIR/$name.pid"))"
        else
            echo "$name: not running"
        fi
    done
    if munge_works; then echo "munged: running"; else echo "munged: not running"; fi
    if alive "$DIR/slurmctld.pid"; then
        echo "node $HOST: $(node_state)"
        echo "export SLURM_CONF=$CONF"
    fi
}

case "${1:-}" in
    start) start ;;
    stop) stop ;;
    status) status ;;
    *)
        echo "usage: $0 start | stop | status" >&2
        exit 2
        ;;
esac
