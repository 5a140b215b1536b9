#!/usr/bin/env bash
# Make sure a PostgreSQL server answers on 127.0.0.1:5432 for the test suite (user postgres, trust
# auth, as on this kind of machine). Starts the installed cluster if it is down; installs and
# configures one only when none is installed. Set PICKGRID_TEST_POSTGRES to use another server.
set -euo pipefail

if [ -n "${PICKGRID_TEST_POSTGRES:-}" ]; then exit 0; fi

ready() { pg_isready -q -h 127.0.0.1 -p 5432 2>/dev/null; }

if command -v pg_isready >/dev/null && ready; then exit 0; fi

sudo=""; [ "$(id -u)" -ne 0 ] && sudo="sudo"

if ! ls /etc/postgresql/*/main >/dev/null 2>&1; then
    echo "ensure-postgres: installing PostgreSQL"
    $sudo apt-get update -qq || true
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends postgresql >/dev/null
    for hba in /etc/postgresql/*/main/pg_hba.conf; do
        $sudo sed -i -E 's/^(local|host)(\s+all\s+all\s+.*)\s(peer|scram-sha-256|md5)$/\1\2 trust/' "$hba"
        $sudo sed -i -E 's/^(local\s+all\s+postgres\s+)peer$/\1trust/' "$hba"
    done
fi

version="$(ls /etc/postgresql | sort -V | tail -1)"
echo "ensure-postgres: starting PostgreSQL $version"
$sudo pg_ctlcluster --skip-systemctl-redirect "$version" main start || true
for _ in $(seq 1 60); do
    ready && exit 0
    sleep 0.5
done
echo "ensure-postgres: PostgreSQL did not come up on 127.0.0.1:5432" >&2
exit 1
