#!/usr/bin/env bash
# Installs PostgreSQL from the Debian packages (run as root, like the rest of CI).
# Only the server binaries are used: cluster.sh runs a throwaway cluster of its own.
set -euo pipefail
if ls /usr/lib/postgresql/*/bin/initdb >/dev/null 2>&1; then
    echo "postgresql already installed: $(ls -d /usr/lib/postgresql/*/bin | head -1)"
    exit 0
fi
if [[ $(id -u) -ne 0 ]]; then
    echo "install.sh: run as root (apt-get install postgresql)" >&2
    exit 1
fi
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends postgresql
ls -d /usr/lib/postgresql/*/bin
