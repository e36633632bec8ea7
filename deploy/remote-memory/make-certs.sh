#!/usr/bin/env bash
# Test credentials for the remote memory (docs/operations.md, "Remote memory"): a test CA, the robot
# gateway's TLS certificate, a random password for the memory host, and the two Zenoh configs rendered
# from the templates beside this script. For trials and tests: a fleet uses its own PKI.
#
#   deploy/remote-memory/make-certs.sh [options] GATEWAY_NAME [MORE_NAMES...]
#
# GATEWAY_NAME: the DNS name or IP address the memory host uses to reach the robot's gateway (it goes into
# the memory's connect endpoint); every name given goes into the certificate's subjectAltName, which the
# memory host checks.
#
# Options:
#   -o DIR    output folder (default: deploy/remote-memory/secrets, which git ignores)
#   -m DIR    where the processes will see the files, written into the configs (default /etc/sage/tls,
#             the mount point in deploy/remote-memory/docker-compose.*.yml)
#   -H        write each file's own absolute path instead of -m (for `sage run` outside containers)
#   -u USER   Zenoh user of the memory host (default sage-memory)
#   -p PORT   the gateway's TLS port (default 7448)
#   -d DAYS   certificate lifetime (default 365)
#   -k DIR    keep the CA's private key in DIR (outside the output folder, mode 600); without -k it is
#             destroyed once the gateway's certificate is signed, so no copy lies beside the secrets
#   -f        overwrite an existing output
#
# Writes (keys and secrets mode 600):
#   DIR/ca/ca.pem                    the test CA's certificate (its key: see -k)
#   DIR/robot/                       for the robot: gateway.pem, gateway.key, users.txt, zenoh-gateway.json5
#                                    (with the memory identity's ACL, gateway-acl.json)
#   DIR/memory-host/                 for the memory host: ca.pem, zenoh-memory.json5 (no secret in it),
#                                    memory.password (SAGE_MEMORY__ZENOH__PASSWORD_FILE)
set -euo pipefail

here="$(cd "$(dirname "$0")" && pwd)"
out="$here/secrets"
mount_dir="/etc/sage/tls"
host_paths=0
user="sage-memory"
port=7448
days=365
force=0
ca_key_dir=""

usage() { sed -n '2,30p' "$0" | sed 's/^# \{0,1\}//'; exit "${1:-0}"; }
while getopts "o:m:Hu:p:d:k:fh" opt; do
  case "$opt" in
    o) out="$OPTARG" ;;
    m) mount_dir="$OPTARG" ;;
    H) host_paths=1 ;;
    u) user="$OPTARG" ;;
    p) port="$OPTARG" ;;
    d) days="$OPTARG" ;;
    k) ca_key_dir="$OPTARG" ;;
    f) force=1 ;;
    h) usage 0 ;;
    *) usage 2 ;;
  esac
done
shift $((OPTIND - 1))
[ $# -ge 1 ] || { echo "make-certs.sh: give the gateway's host name or address (see -h)" >&2; exit 2; }
command -v openssl >/dev/null || { echo "make-certs.sh: openssl is missing (apt-get install openssl)" >&2; exit 1; }
[[ "$user" =~ ^[A-Za-z0-9_.-]+$ ]] || { echo "make-certs.sh: user must be letters, digits, _ . -" >&2; exit 2; }
[[ "$port" =~ ^[0-9]+$ ]] && [ "$port" -ge 1 ] && [ "$port" -le 65535 ] \
  || { echo "make-certs.sh: -p needs a port number, got $port" >&2; exit 2; }
if [ -e "$out/ca/ca.pem" ] && [ "$force" = 0 ]; then
  echo "make-certs.sh: $out already holds credentials; -f replaces them" >&2
  exit 1
fi

umask 077
mkdir -p "$out/ca" "$out/robot" "$out/memory-host"
out="$(cd "$out" && pwd)"
if [ -n "$ca_key_dir" ]; then
  mkdir -p "$ca_key_dir"
  ca_key_dir="$(cd "$ca_key_dir" && pwd)"
  case "$ca_key_dir/" in
    "$out"/*) echo "make-certs.sh: -k must name a folder outside $out" >&2; exit 2 ;;
  esac
fi
ca_key="$(mktemp)"

# subjectAltName: IP for addresses (IPv4 or IPv6), DNS for names.
san=""
for name in "$@"; do
  if [[ "$name" =~ ^[0-9.]+$ || "$name" == *:* ]]; then entry="IP:$name"; else entry="DNS:$name"; fi
  san="${san:+$san,}$entry"
done
gateway_host="$1"
[[ "$gateway_host" == *:* ]] && gateway_host="[$gateway_host]"

ec=(-newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes)
openssl req -x509 "${ec[@]}" -days "$days" -subj "/CN=SAGE test CA" \
  -keyout "$ca_key" -out "$out/ca/ca.pem" \
  -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign" 2>/dev/null

extfile="$(mktemp)"
csr="$(mktemp)"
trap 'rm -f "$extfile" "$csr" "$ca_key"' EXIT
printf '%s\n' "subjectAltName=$san" "basicConstraints=critical,CA:FALSE" \
  "keyUsage=critical,digitalSignature,keyEncipherment" "extendedKeyUsage=serverAuth" > "$extfile"
openssl req -new "${ec[@]}" -subj "/CN=$1" -keyout "$out/robot/gateway.key" -out "$csr" 2>/dev/null
openssl x509 -req -in "$csr" -CA "$out/ca/ca.pem" -CAkey "$ca_key" -set_serial "0x$(openssl rand -hex 16)" \
  -days "$days" -extfile "$extfile" -out "$out/robot/gateway.pem" 2>/dev/null
cp "$out/ca/ca.pem" "$out/memory-host/ca.pem"

[ -z "$ca_key_dir" ] || cp "$ca_key" "$ca_key_dir/ca.key"

password="$(openssl rand -hex 24)"
printf '%s:%s\n' "$user" "$password" > "$out/robot/users.txt"
printf '%s\n' "$password" > "$out/memory-host/memory.password"
acl="$(sed "s|@USER@|$user|g" "$here/gateway-acl.json")"

render() {  # template, output, folder the output's process sees
  sed -e "s|@TLS_DIR@|$3|g" -e "s|@GATEWAY_HOST@|$gateway_host|g" -e "s|@GATEWAY_PORT@|$port|g" \
      -e "s|^  access_control: .*@ACL@.*$|  access_control: $acl,|" "$1" > "$2"
}
if [ "$host_paths" = 1 ]; then robot_dir="$out/robot"; memory_dir="$out/memory-host"
else robot_dir="$mount_dir"; memory_dir="$mount_dir"; fi
render "$here/zenoh-gateway.json5" "$out/robot/zenoh-gateway.json5" "$robot_dir"
render "$here/zenoh-memory.json5" "$out/memory-host/zenoh-memory.json5" "$memory_dir"
chmod 644 "$out/ca/ca.pem" "$out/memory-host/ca.pem" "$out/robot/gateway.pem" "$out/robot/zenoh-gateway.json5"

if [ -n "$ca_key_dir" ]; then kept="the CA key is in $ca_key_dir/ca.key"; else kept="the CA key is destroyed (-k keeps it)"; fi
echo "make-certs.sh: wrote $out/{ca,robot,memory-host} for gateway tls/$gateway_host:$port (SAN $san); $kept"
