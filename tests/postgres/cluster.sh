#!/usr/bin/env bash
# A throwaway PostgreSQL cluster on loopback for the tests and benchmarks.
#   cluster.sh start DIR [PORT]  initdb in DIR (owned by the postgres user, since
#                                PostgreSQL refuses to run as root), start it on
#                                127.0.0.1:PORT (default 54329), print its URL
#   cluster.sh stop DIR          stop it (the data stays in DIR until removed)
# Trust authentication on loopback only: a test cluster, never a deployment.
set -euo pipefail
cmd=${1:?usage: cluster.sh start|stop DIR [PORT]}
dir=${2:?usage: cluster.sh start|stop DIR [PORT]}
port=${3:-54329}
bin=$(ls -d /usr/lib/postgresql/*/bin | sort -V | tail -1)
as_owner() {
    if [[ $(id -u) -eq 0 ]]; then su postgres -s /bin/sh -c "$*"; else sh -c "$*"; fi
}
case $cmd in
start)
    mkdir -p "$dir"
    if [[ $(id -u) -eq 0 ]]; then chown postgres "$dir"; fi
    if [[ ! -f $dir/PG_VERSION ]]; then
        as_owner "'$bin/initdb' -D '$dir' -U postgres --auth=trust --no-locale -E UTF8" >"$dir.initdb.log"
    fi
    as_owner "'$bin/pg_ctl' -D '$dir' -l '$dir/server.log' -w -o \"-p $port -k '$dir' -c listen_addresses=127.0.0.1 -c max_connections=400 -c fsync=on\" start" >/dev/null
    echo "postgres://postgres@127.0.0.1:$port/postgres"
    ;;
stop)
    if [[ -f $dir/postmaster.pid ]]; then
        as_owner "'$bin/pg_ctl' -D '$dir' -m fast -w stop" >/dev/null
    fi
    ;;
*)
    echo "cluster.sh: unknown command $cmd" >&2
    exit 2
    ;;
esac
