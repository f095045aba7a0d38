#!/usr/bin/env bash
# A single-node SLURM on this machine, from Debian's packages: installs
# munge + slurmctld + slurmd + the client tools (apt-get, non-interactive)
# if missing, writes a minimal slurm.conf for localhost (1 node, up to 2
# CPUs, select/cons_tres, proctrack/linuxproc, no cgroups, no accounting),
# starts munged, slurmctld and slurmd by hand (no systemd needed), and runs
# a trivial job to prove that jobs run. Needs root. Idempotent: daemons that
# already answer are kept.
#
#   scripts/slurm_local.sh          # set up and start; exit 0 when a job has run
#   scripts/slurm_local.sh stop     # stop the daemons this script started
#
# Exit status: 0 ready, 1 SLURM could not be set up (the reason on stderr).
set -uo pipefail

STATE=/var/lib/grains-slurm-local # pid files of the daemons started here
CONF=/etc/slurm/slurm.conf
log() { echo "slurm_local: $*" >&2; }
die() {
	log "$*"
	exit 1
}

if [ "${1:-}" = stop ]; then
	for d in slurmd slurmctld munged; do
		if [ -f "$STATE/$d.pid" ]; then
			pid=$(cat "$STATE/$d.pid")
			if kill "$pid" 2>/dev/null; then
				for _ in $(seq 1 20); do
					kill -0 "$pid" 2>/dev/null || break
					[ "$(ps -o stat= -p "$pid" 2>/dev/null | cut -c1)" = Z ] && break # exited, not reaped by its parent
					sleep 0.5
				done
				log "stopped $d ($pid)"
			fi
			rm -f "$STATE/$d.pid"
		fi
	done
	exit 0
fi

[ "$(id -u)" = 0 ] || die "needs root (apt-get, daemons)"

# --- install -----------------------------------------------------------------
if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null ||
	! command -v sbatch >/dev/null || ! command -v munged >/dev/null; then
	command -v apt-get >/dev/null || die "no apt-get: not a Debian-like system"
	log "installing slurmctld slurmd slurm-client munge (apt-get)"
	export DEBIAN_FRONTEND=noninteractive
	apt-get update -qq >/dev/null 2>&1 || log "apt-get update failed (trying the install anyway)"
	apt-get install -y -qq --no-install-recommends slurmctld slurmd slurm-client munge \
		>/tmp/grains-slurm-apt.log 2>&1 ||
		die "apt-get install failed (see /tmp/grains-slurm-apt.log)"
fi
mkdir -p "$STATE"

# --- munge ---------------------------------------------------------------------
if ! munge -n </dev/null 2>/dev/null | unmunge >/dev/null 2>&1; then
	install -d -o munge -g munge -m 0700 /etc/munge /var/lib/munge /var/log/munge
	install -d -o munge -g munge -m 0755 /run/munge
	if [ ! -s /etc/munge/munge.key ]; then
		if command -v mungekey >/dev/null; then
			mungekey --create --keyfile=/etc/munge/munge.key >/dev/null 2>&1
		else
			dd if=/dev/urandom of=/etc/munge/munge.key bs=1 count=1024 2>/dev/null
		fi
	fi
	chown munge:munge /etc/munge/munge.key
	chmod 0400 /etc/munge/munge.key
	log "starting munged"
	if command -v runuser >/dev/null; then
		runuser -u munge -- /usr/sbin/munged || die "munged did not start"
	else
		su -s /bin/sh munge -c /usr/sbin/munged || die "munged did not start"
	fi
	sleep 1
	cp /run/munge/munged.pid "$STATE/munged.pid" 2>/dev/null || true
	munge -n </dev/null | unmunge >/dev/null 2>&1 || die "munge does not work (munge -n | unmunge failed)"
fi

# --- slurm.conf ------------------------------------------------------------------
NODE=$(hostname -s 2>/dev/null || hostname)
[ -n "$NODE" ] || die "no host name"
NCPU=$(nproc 2>/dev/null || echo 1)
[ "$NCPU" -gt 2 ] && NCPU=2
mkdir -p /etc/slurm /var/spool/slurmctld /var/spool/slurmd /var/log/slurm
if [ ! -f "$CONF" ] || grep -q "written by grains scripts/slurm_local.sh" "$CONF"; then
	cat >"$CONF" <<EOF
# written by grains scripts/slurm_local.sh: a single-node cluster on localhost
ClusterName=grains-local
SlurmctldHost=$NODE(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
ReturnToService=2
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
SlurmctldPidFile=$STATE/slurmctld.pid
SlurmdPidFile=$STATE/slurmd.pid
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
SlurmctldPort=6817
SlurmdPort=6818
NodeName=$NODE NodeAddr=127.0.0.1 CPUs=$NCPU State=UNKNOWN
PartitionName=debug Nodes=$NODE Default=YES MaxTime=INFINITE State=UP
EOF
else
	log "keeping the existing $CONF (not written by this script)"
fi

# --- daemons ---------------------------------------------------------------------
if ! scontrol ping 2>/dev/null | grep -q "is UP"; then
	log "starting slurmctld"
	/usr/sbin/slurmctld -c >/dev/null 2>&1 || true # -c: a clean state, no old jobs
	for _ in $(seq 1 30); do
		scontrol ping 2>/dev/null | grep -q "is UP" && break
		sleep 1
	done
	scontrol ping 2>/dev/null | grep -q "is UP" ||
		die "slurmctld does not answer (tail of /var/log/slurm/slurmctld.log: $(tail -3 /var/log/slurm/slurmctld.log 2>/dev/null | tr '\n' ' '))"
fi
node_state() { sinfo -h -n "$NODE" -o %T 2>/dev/null | head -1; }
if ! pgrep -x slurmd >/dev/null; then
	log "starting slurmd (node $NODE, $NCPU CPUs)"
	/usr/sbin/slurmd -N "$NODE" >/dev/null 2>&1 ||
		die "slurmd did not start (tail of /var/log/slurm/slurmd.log: $(tail -3 /var/log/slurm/slurmd.log 2>/dev/null | tr '\n' ' '))"
fi
for _ in $(seq 1 30); do
	case "$(node_state)" in idle* | mixed* | allocated*) break ;; esac
	sleep 1
done
case "$(node_state)" in
idle* | mixed* | allocated*) ;;
drain* | down*)
	scontrol update NodeName="$NODE" State=RESUME >/dev/null 2>&1
	sleep 2
	case "$(node_state)" in idle* | mixed* | allocated*) ;; *)
		die "node $NODE is $(node_state): $(sinfo -h -R 2>/dev/null | head -1)" ;;
	esac
	;;
*) die "node $NODE is '$(node_state)' after 30 s (see /var/log/slurm/slurmd.log)" ;;
esac

# --- a trivial job -----------------------------------------------------------------
out=$(timeout 60 srun -N1 -n1 -t 1 echo grains-slurm-ok 2>&1) ||
	die "a trivial job did not run: $out"
[ "$out" = grains-slurm-ok ] || die "a trivial job printed '$out'"
log "ready: node $NODE $(node_state), $NCPU CPUs, partition debug"
