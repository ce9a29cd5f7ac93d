#!/usr/bin/env bash
# A real one-node SLURM cluster on this machine, for the `slurm` tests and for trying the
# SLURM path on a laptop: munge, MariaDB, slurmdbd (accounting: without it a cancelled or
# timed-out job leaves submitit waiting forever), slurmctld and slurmd, run as plain
# background processes (no systemd), all state under one folder.
#
#   launchers/slurm_cluster.sh install   # Debian packages (root; idempotent)
#   launchers/slurm_cluster.sh start     # idempotent; prints `export SLURM_CONF=...`
#   launchers/slurm_cluster.sh status
#   launchers/slurm_cluster.sh stop      # stops only the daemons this script started (pid files)
#   launchers/slurm_cluster.sh conf      # the path of the generated slurm.conf
#
# Clients find the cluster through SLURM_CONF (nothing is written under /etc):
#   eval "$(launchers/slurm_cluster.sh start)"; sinfo
# HPO_RS_SLURM_DIR (default /tmp/hpo_rs_slurm) holds the state, logs and pid files;
# HPO_RS_SLURM_DB_PORT (default 3307) is MariaDB's loopback port; HPO_RS_SLURM_CPUS (default
# twice the cores) the node's CPU slots.
set -euo pipefail

DIR=${HPO_RS_SLURM_DIR:-/tmp/hpo_rs_slurm}
DB_PORT=${HPO_RS_SLURM_DB_PORT:-3307}
CPUS=${HPO_RS_SLURM_CPUS:-$((2 * $(nproc)))}
CLUSTER=hpo_rs
MUNGE_SOCKET=/run/munge/munge.socket.2
PACKAGES=(slurmctld slurmd slurm-client munge slurmdbd mariadb-server)
DAEMONS=(munged mariadbd slurmdbd slurmctld slurmd)  # start order; stop is the reverse

log() { echo "slurm_cluster: $*" >&2; }
die() { log "$*"; exit 1; }

pid_alive() {  # the daemon's pid file names a live process
  local file="$DIR/run/$1.pid"
  [[ -s "$file" ]] && kill -0 "$(cat "$file")" 2>/dev/null
}

wait_for() {  # wait_for SECONDS DESCRIPTION COMMAND...
  local seconds=$1 what=$2; shift 2
  local deadline=$((SECONDS + seconds))
  until "$@" >/dev/null 2>&1; do
    ((SECONDS < deadline)) || die "$what did not come up in ${seconds} s (logs: $DIR/log)"
    sleep 0.5
  done
}

install_packages() {
  local missing=()
  for package in "${PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q "install ok installed" \
      || missing+=("$package")
  done
  if ((${#missing[@]})); then
    log "installing ${missing[*]}"
    local sudo=(); [[ $(id -u) -eq 0 ]] || sudo=(sudo)
    # policy-rc.d keeps the packages' own services from starting: this script runs its own.
    "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -q \
      --no-install-recommends "${missing[@]}" >&2 || {
      "${sudo[@]}" apt-get update -q >&2
      "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -q \
        --no-install-recommends "${missing[@]}" >&2
    }
  fi
}

write_configs() {
  mkdir -p "$DIR"/{run,log,state,spool,munge,mysql}
  if [[ ! -s "$DIR/munge/munge.key" ]]; then
    dd if=/dev/urandom of="$DIR/munge/munge.key" bs=1024 count=1 status=none
    chmod 400 "$DIR/munge/munge.key"
  fi
  local memory user
  memory=$(slurmd -C | head -1 | sed -E 's/.*RealMemory=([0-9]+).*/\1/')
  user=$(id -un)
  local auth="AuthInfo=cred_expire=10"
  cat > "$DIR/slurm.conf" <<EOF
# Written by launchers/slurm_cluster.sh; regenerated at every start.
ClusterName=$CLUSTER
SlurmctldHost=localhost
SlurmUser=$user
SlurmdUser=$user
AuthType=auth/munge
CredType=cred/munge
$auth
StateSaveLocation=$DIR/state
SlurmdSpoolDir=$DIR/spool
SlurmctldPidFile=$DIR/run/slurmctld.pid
SlurmdPidFile=$DIR/run/slurmd.pid
SlurmctldLogFile=$DIR/log/slurmctld.log
SlurmdLogFile=$DIR/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU_Memory
# The node offers CPUS slots (default twice the cores), so a driver job and its trainings fit
# on a laptop; config_overrides lets slurmd accept more slots than cores.
SlurmdParameters=config_overrides
DefMemPerCPU=1024
MpiDefault=none
ReturnToService=2
# Requeues and scheduling in seconds, not minutes (SLURM's defaults suit big clusters).
SchedulerParameters=bf_interval=2,sched_interval=2
KillWait=2
MinJobAge=300
InactiveLimit=0
AccountingStorageType=accounting_storage/slurmdbd
AccountingStorageHost=localhost
JobAcctGatherType=jobacct_gather/none
NodeName=localhost CPUs=$CPUS RealMemory=$memory State=UNKNOWN
PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP
EOF
  cat > "$DIR/slurmdbd.conf" <<EOF
AuthType=auth/munge
$auth
DbdHost=localhost
SlurmUser=$user
PidFile=$DIR/run/slurmdbd.pid
LogFile=$DIR/log/slurmdbd.log
StorageType=accounting_storage/mysql
StorageHost=127.0.0.1
StoragePort=$DB_PORT
StorageUser=slurm
StoragePass=slurm
StorageLoc=slurm_acct_db
EOF
  chmod 600 "$DIR/slurmdbd.conf"
}

start_munged() {
  # munge's default socket: SLURM's clients (sacctmgr's connection to slurmdbd) ignore
  # AuthInfo=socket=..., so a second munged beside a system one is not possible.
  if [[ -S "$MUNGE_SOCKET" ]] && munge -n -S "$MUNGE_SOCKET" >/dev/null 2>&1; then
    die "a munged not started by this script answers on $MUNGE_SOCKET; stop it first"
  fi
  mkdir -p "$(dirname "$MUNGE_SOCKET")"
  munged --key-file="$DIR/munge/munge.key" --socket="$MUNGE_SOCKET" \
    --pid-file="$DIR/run/munged.pid" --log-file="$DIR/log/munged.log" \
    --seed-file="$DIR/munge/munge.seed" --force
  wait_for 10 munged munge -n -S "$MUNGE_SOCKET"
}

db() { mariadb --protocol=socket --socket="$DIR/mysql/mysql.sock" -uroot "$@"; }

start_mariadbd() {
  if [[ ! -d "$DIR/mysql/data/mysql" ]]; then
    mariadb-install-db --no-defaults --datadir="$DIR/mysql/data" --user="$(id -un)" \
      --auth-root-authentication-method=socket --skip-test-db >"$DIR/log/mariadb-install.log" 2>&1
  fi
  mariadbd --no-defaults --datadir="$DIR/mysql/data" --user="$(id -un)" \
    --socket="$DIR/mysql/mysql.sock" --bind-address=127.0.0.1 --port="$DB_PORT" \
    --pid-file="$DIR/run/mariadbd.pid" --log-error="$DIR/log/mariadb.log" \
    --innodb-buffer-pool-size=64M --innodb-lock-wait-timeout=900 >/dev/null 2>&1 &
  wait_for 30 MariaDB db -e "SELECT 1"
  db -e "CREATE USER IF NOT EXISTS 'slurm'@'127.0.0.1' IDENTIFIED BY 'slurm';
         CREATE DATABASE IF NOT EXISTS slurm_acct_db;
         GRANT ALL ON slurm_acct_db.* TO 'slurm'@'127.0.0.1'; FLUSH PRIVILEGES;"
}

start_slurmdbd() {
  SLURM_CONF="$DIR/slurm.conf" slurmdbd  # reads slurmdbd.conf beside SLURM_CONF
  wait_for 30 slurmdbd env SLURM_CONF="$DIR/slurm.conf" sacctmgr -n show cluster
  if ! SLURM_CONF="$DIR/slurm.conf" sacctmgr -n -P show cluster format=cluster | grep -qx "$CLUSTER"; then
    SLURM_CONF="$DIR/slurm.conf" sacctmgr -i add cluster "$CLUSTER" >/dev/null
  fi
}

start_slurmctld() {
  SLURM_CONF="$DIR/slurm.conf" slurmctld -f "$DIR/slurm.conf"
  wait_for 30 slurmctld env SLURM_CONF="$DIR/slurm.conf" scontrol ping
}

start_slurmd() {
  SLURM_CONF="$DIR/slurm.conf" slurmd -f "$DIR/slurm.conf" -N localhost
  wait_for 30 "the node" node_idle
}

node_idle() {
  SLURM_CONF="$DIR/slurm.conf" sinfo -h -N -o %t | grep -Eq '^(idle|mix|alloc)'
}

start() {
  install_packages  # idempotent: installs only what is missing
  local running=0
  for daemon in "${DAEMONS[@]}"; do pid_alive "$daemon" && running=$((running + 1)); done
  if ((running == ${#DAEMONS[@]})); then
    log "already running ($DIR)"
  else
    ((running == 0)) || stop
    write_configs
    for daemon in "${DAEMONS[@]}"; do
      "start_$daemon"
      log "$daemon up"
    done
  fi
  echo "export SLURM_CONF=$DIR/slurm.conf"
}

stop() {
  local i daemon pid
  for ((i = ${#DAEMONS[@]} - 1; i >= 0; i--)); do
    daemon=${DAEMONS[i]}
    if pid_alive "$daemon"; then
      pid=$(cat "$DIR/run/$daemon.pid")
      kill "$pid"
      for _ in $(seq 40); do kill -0 "$pid" 2>/dev/null || break; sleep 0.25; done
      kill -0 "$pid" 2>/dev/null && kill -9 "$pid"
      log "$daemon stopped"
    fi
    rm -f "$DIR/run/$daemon.pid"
  done
}

status() {
  local down=0
  for daemon in "${DAEMONS[@]}"; do
    if pid_alive "$daemon"; then echo "$daemon: running"; else echo "$daemon: stopped"; down=1; fi
  done
  ((down == 0)) && SLURM_CONF="$DIR/slurm.conf" sinfo
  return "$down"
}

case "${1:-}" in
  install) install_packages ;;
  start) start ;;
  stop) stop ;;
  status) status ;;
  conf) echo "$DIR/slurm.conf" ;;
  *) echo "usage: $0 install|start|stop|status|conf" >&2; exit 2 ;;
esac
