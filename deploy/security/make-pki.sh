#!/usr/bin/env bash
# Makes everything DDS Security needs for one laof pool, with openssl only:
#
#   OUT/ca.pem, ca.key                 the pool's CA (identity CA and permissions CA)
#   OUT/<role>/cert.pem, key.pem        an identity per role: coordinator, worker, client
#   OUT/governance.xml -> .p7s          domain rules: no unauthenticated participants, join
#                                       access control, discovery/liveliness/RTPS protection,
#                                       every laof_* topic read/write access controlled and
#                                       encrypted (or signed only with --sign-only)
#   OUT/permissions.xml -> .p7s         one grant per role: which topics it may publish and
#                                       subscribe (see below)
#   OUT/<role>.xml                      a Cyclone configuration for that role: the base
#                                       configuration (--base, default deploy/dds/loopback.xml)
#                                       with the <Security> section added; pass it as
#                                       --dds-config OUT/<role>.xml or CYCLONEDDS_URI=file://...
#
# Grants (the IDL's topic table, idl/laof_service.idl):
#   coordinator  publishes job_status, job_result, worker_admission, assign, params, log;
#                subscribes submit, cancel, worker_status, shard_result
#   worker       publishes worker_status, shard_result, log, grad_range, param_range;
#                subscribes assign, params, grad_range, param_range
#   client       publishes submit, cancel; subscribes job_status, job_result, worker_status,
#                worker_admission, log
# Every participant also creates the topics it does not use (server/transport/topics.cpp creates
# all twelve): each grant has a second rule naming every topic in a partition no program uses.
#
# Per-id identities (issue 14), with --workers ID,... and --clients ID,...: one certificate per
# id (subject CN=<id>, OU=worker or OU=client), OUT/worker-<id>/ and OUT/client-<id>/ with
# their configurations OUT/worker-<id>.xml and OUT/client-<id>.xml, each granted only its own
# partitions (server/transport/origin.h; NS is --partition, default any):
#   worker w     publishes worker_status, log in "NS.from.w" and shard_result in "NS.coord.w";
#                subscribes assign, params in "NS.w.w" (so no --public-status); the sharded
#                reduction (reduce_ranges > 1): publishes param_range in "NS.peer.w" and
#                grad_range in "NS.w.*" (to the ranges' owners), subscribes grad_range in
#                "NS.w.w" and param_range in "NS.peer.*"
#   client u     publishes submit, cancel in "NS.from.u" (run laof with --client u);
#                subscribes what the client role subscribes
# Run the coordinator with --bind-ids: it then counts a sample only when its writer's partition
# names the worker or client id the sample claims, so an identity cannot report another
# worker's results or status, nor submit or cancel as another client. The role identities stay
# (a role-based worker or client may still claim any id: use those only where that is fine).
#
# Usage: make-pki.sh [--out DIR] [--base FILE] [--domain N] [--days N] [--sign-only]
#                    [--workers ID,...] [--clients ID,...] [--partition NS]
#                    [--extra-ca NAME]     also make a second, unrelated CA with a "rogue"
#                                          identity and OUT/NAME.xml trusting only itself
#                    [--bench]             also an identity "bench" allowed every topic, for
#                                          `laof bench service`, which runs every role with one
#                                          configuration (deploy/security/bench.sh); not for pools
# Idempotent only in the sense that it overwrites OUT. Keys are unencrypted (mode 0600): keep
# OUT on the host that runs the role, and give each host only its own key.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
out="${here}/out"
base="${here}/../dds/loopback.xml"
domain="*"
days=365
protection=ENCRYPT
extra_ca=""
bench=0
worker_ids=()
client_ids=()
ns="*"
while (($#)); do
  case "$1" in
    --out) out="$2"; shift 2 ;;
    --base) base="$2"; shift 2 ;;
    --domain) domain="$2"; shift 2 ;;
    --days) days="$2"; shift 2 ;;
    --sign-only) protection=SIGN; shift ;;
    --extra-ca) extra_ca="$2"; shift 2 ;;
    --bench) bench=1; shift ;;
    --workers) IFS=, read -r -a worker_ids <<<"$2"; shift 2 ;;
    --clients) IFS=, read -r -a client_ids <<<"$2"; shift 2 ;;
    --partition) ns="$2"; shift 2 ;;
    -h | --help) sed -n '2,47p' "${BASH_SOURCE[0]}"; exit 0 ;;
    *) echo "make-pki.sh: unknown option '$1'" >&2; exit 2 ;;
  esac
done
for id in "${worker_ids[@]}" "${client_ids[@]}"; do
  [[ "$id" =~ ^[A-Za-z0-9_.:@-]{1,64}$ ]] || { echo "make-pki.sh: id '$id' is not 1-64 characters of [A-Za-z0-9_.:@-]" >&2; exit 2; }
done
for id in "${worker_ids[@]}"; do
  [[ "$id" != *@* ]] || { echo "make-pki.sh: worker id '$id' may not contain '@'" >&2; exit 2; }
done
[[ "$ns" =~ ^[A-Za-z0-9_.:*-]+$ ]] || { echo "make-pki.sh: --partition '$ns' has characters outside [A-Za-z0-9_.:*-]" >&2; exit 2; }
command -v openssl >/dev/null || { echo "make-pki.sh: openssl not found (deploy/install-deps.sh)" >&2; exit 1; }
[[ -f "$base" ]] || { echo "make-pki.sh: base configuration '$base' not found" >&2; exit 1; }
grep -q '</Domain>' "$base" || { echo "make-pki.sh: '$base' has no </Domain>" >&2; exit 1; }

mkdir -p "$out"
out="$(cd "$out" && pwd)"
base="$(cd "$(dirname "$base")" && pwd)/$(basename "$base")"
umask 077
plugins=/usr/lib/x86_64-linux-gnu/libddsc0debian
[[ -f "$plugins/libdds_security_auth.so" ]] || plugins=""  # elsewhere: found on the library path
lib() { [[ -n "$plugins" ]] && echo "$plugins/libdds_security_$1.so" || echo "dds_security_$1"; }

# dds domain ids in the documents: "*" means any (a range 0-230).
if [[ "$domain" == "*" ]]; then
  domains='<id_range><min>0</min><max>230</max></id_range>'
else
  domains="<id>${domain}</id>"
fi

make_ca() {  # dir subject
  openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -sha256 \
    -days "$days" -subj "$2" -keyout "$1/ca.key" -out "$1/ca.pem" 2>/dev/null
}
make_identity() {  # cadir dir subject
  mkdir -p "$2"
  openssl req -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -sha256 \
    -subj "$3" -keyout "$2/key.pem" -out "$2/req.csr" 2>/dev/null
  openssl x509 -req -in "$2/req.csr" -CA "$1/ca.pem" -CAkey "$1/ca.key" -CAcreateserial \
    -days "$days" -sha256 -out "$2/cert.pem" 2>/dev/null
  rm -f "$2/req.csr"
}
sign() {  # cadir in out
  openssl smime -sign -in "$2" -text -out "$3" -signer "$1/ca.pem" -inkey "$1/ca.key"
}

subject() { echo "/C=NL/O=laof/CN=laof-$1"; }
id_subject() { echo "/C=NL/O=laof/OU=$1/CN=$2"; }  # worker|client id
id_subject_dn() { echo "CN=$2,OU=$1,O=laof,C=NL"; }
# The subject as it appears in the permissions document (RFC 4514 order of the certificate).
subject_dn() { echo "CN=laof-$1,O=laof,C=NL"; }

make_ca "$out" "/C=NL/O=laof/CN=laof pool CA"
roles=(coordinator worker client)
((bench)) && roles+=(bench)
for role in "${roles[@]}"; do
  make_identity "$out" "$out/$role" "$(subject "$role")"
done
for id in "${worker_ids[@]}"; do make_identity "$out" "$out/worker-$id" "$(id_subject worker "$id")"; done
for id in "${client_ids[@]}"; do make_identity "$out" "$out/client-$id" "$(id_subject client "$id")"; done

topic_rule() {  # topic expression
  cat <<EOF
        <topic_rule>
          <topic_expression>$1</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>${protection}</metadata_protection_kind>
          <data_protection_kind>${protection}</data_protection_kind>
        </topic_rule>
EOF
}

cat >"$out/governance.xml" <<EOF
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains>${domains}</domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>${protection}</discovery_protection_kind>
      <liveliness_protection_kind>${protection}</liveliness_protection_kind>
      <rtps_protection_kind>${protection}</rtps_protection_kind>
      <topic_access_rules>
$(topic_rule 'laof_*')
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
EOF

topics_xml() {  # publish|subscribe topic...
  local kind="$1"
  shift
  echo "          <${kind}>"
  echo "            <topics>"
  for t in "$@"; do echo "              <topic>laof_${t}</topic>"; done
  echo "            </topics>"
  echo "            <partitions><partition>*</partition></partitions>"
  echo "          </${kind}>"
}
grant() {  # role "publish topics" "subscribe topics"
  local notbefore notafter
  notbefore="$(date -u +%Y-%m-%dT%H:%M:%S)"
  notafter="$(date -u -d "+${days} days" +%Y-%m-%dT%H:%M:%S)"
  cat <<EOF
    <grant name="laof_$1">
      <subject_name>$(subject_dn "$1")</subject_name>
      <validity><not_before>${notbefore}</not_before><not_after>${notafter}</not_after></validity>
      <allow_rule>
        <domains>${domains}</domains>
$(topics_xml publish $2)
$(topics_xml subscribe $3)
      </allow_rule>
      <allow_rule>
        <domains>${domains}</domains>
$(topics_xml subscribe $all_topics | sed "s#<partition>\*</partition>#<partition>${topic_only}</partition>#")
      </allow_rule>
      <default>DENY</default>
    </grant>
EOF
}

# A per-id grant: each (publish|subscribe, topics, partition) triple a criteria of its own.
id_grant() {  # worker|client id
  local notbefore notafter
  notbefore="$(date -u +%Y-%m-%dT%H:%M:%S)"
  notafter="$(date -u -d "+${days} days" +%Y-%m-%dT%H:%M:%S)"
  echo "    <grant name=\"laof_$1_$2\">"
  echo "      <subject_name>$(id_subject_dn "$1" "$2")</subject_name>"
  echo "      <validity><not_before>${notbefore}</not_before><not_after>${notafter}</not_after></validity>"
  echo "      <allow_rule>"
  echo "        <domains>${domains}</domains>"
  if [[ "$1" == worker ]]; then
    criteria publish "${ns}.from.$2" worker_status log
    criteria publish "${ns}.coord.$2" shard_result
    criteria subscribe "${ns}.w.$2" assign params grad_range
    criteria publish "${ns}.peer.$2" param_range
    criteria publish "${ns}.w.*" grad_range
    criteria subscribe "${ns}.peer.*" param_range
  else
    criteria publish "${ns}.from.$2" submit cancel
    criteria subscribe '*' job_status job_result worker_status worker_admission log
  fi
  echo "      </allow_rule>"
  echo "      <allow_rule>"
  echo "        <domains>${domains}</domains>"
  criteria subscribe "${topic_only}" $all_topics
  echo "      </allow_rule>"
  echo "      <default>DENY</default>"
  echo "    </grant>"
}
criteria() {  # publish|subscribe partition topic...
  local kind="$1" partition="$2"
  shift 2
  echo "        <${kind}>"
  echo "          <topics>"
  for t in "$@"; do echo "            <topic>laof_${t}</topic>"; done
  echo "          </topics>"
  echo "          <partitions><partition>${partition}</partition></partitions>"
  echo "        </${kind}>"
}

# Every program creates all twelve topics (server/transport/topics.cpp), and Cyclone allows a
# topic only to a participant whose grant names it. The second allow rule of each grant names
# every topic for a partition no laof program uses (its characters are outside the partition
# alphabet laof accepts), so topics can be created while readers and writers stay limited to
# the first rule.
all_topics="submit cancel job_status job_result worker_status worker_admission assign params
            shard_result log grad_range param_range"
topic_only='!create-topics-only!'
cat >"$out/permissions.xml" <<EOF
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
$(grant coordinator "job_status job_result worker_admission assign params log" "submit cancel worker_status shard_result")
$(grant worker "worker_status shard_result log grad_range param_range" "assign params grad_range param_range")
$(grant client "submit cancel" "job_status job_result worker_status worker_admission log")
$( ((bench)) && grant bench "$all_topics" "$all_topics")
$(for id in "${worker_ids[@]}"; do id_grant worker "$id"; done)
$(for id in "${client_ids[@]}"; do id_grant client "$id"; done)
  </permissions>
</dds>
EOF

sign "$out" "$out/governance.xml" "$out/governance.p7s"
sign "$out" "$out/permissions.xml" "$out/permissions.p7s"

security_xml() {  # identity-dir ca.pem governance.p7s permissions.p7s
  cat <<EOF
    <Security>
      <Authentication>
        <Library path="$(lib auth)" initFunction="init_authentication" finalizeFunction="finalize_authentication"/>
        <IdentityCA>file:$2</IdentityCA>
        <IdentityCertificate>file:$1/cert.pem</IdentityCertificate>
        <PrivateKey>file:$1/key.pem</PrivateKey>
      </Authentication>
      <AccessControl>
        <Library path="$(lib ac)" initFunction="init_access_control" finalizeFunction="finalize_access_control"/>
        <PermissionsCA>file:$2</PermissionsCA>
        <Governance>file:$3</Governance>
        <Permissions>file:$4</Permissions>
      </AccessControl>
      <Cryptographic>
        <Library path="$(lib crypto)" initFunction="init_crypto" finalizeFunction="finalize_crypto"/>
      </Cryptographic>
    </Security>
EOF
}
role_config() {  # name identity-dir ca.pem governance.p7s permissions.p7s
  local block
  block="$(security_xml "$2" "$3" "$4" "$5")"
  awk -v block="$block" '
    /<\/Domain>/ && !done { print block; done = 1 }
    { print }' "$base" >"$out/$1.xml"
  chmod 0644 "$out/$1.xml"
}
for role in "${roles[@]}"; do
  role_config "$role" "$out/$role" "$out/ca.pem" "$out/governance.p7s" "$out/permissions.p7s"
done
for name in "${worker_ids[@]/#/worker-}" "${client_ids[@]/#/client-}"; do
  role_config "$name" "$out/$name" "$out/ca.pem" "$out/governance.p7s" "$out/permissions.p7s"
done

if [[ -n "$extra_ca" ]]; then
  # A CA nobody trusts, with an identity whose subject copies the worker's, and its own
  # governance and permissions (allowing everything): what an intruder can make on its own.
  rogue="$out/$extra_ca"
  mkdir -p "$rogue"
  make_ca "$rogue" "/C=NL/O=laof/CN=laof pool CA"
  make_identity "$rogue" "$rogue/id" "$(subject worker)"
  sed 's#<default>DENY</default>#<default>ALLOW</default>#' "$out/permissions.xml" >"$rogue/permissions.xml"
  sign "$rogue" "$out/governance.xml" "$rogue/governance.p7s"
  sign "$rogue" "$rogue/permissions.xml" "$rogue/permissions.p7s"
  role_config "$extra_ca" "$rogue/id" "$rogue/ca.pem" "$rogue/governance.p7s" "$rogue/permissions.p7s"
fi
chmod 0644 "$out"/*.pem "$out"/*.p7s "$out"/*.xml "$out"/*/cert.pem 2>/dev/null || true
((${#worker_ids[@]} + ${#client_ids[@]})) &&
  echo "make-pki.sh: per-id identities: ${worker_ids[*]/#/worker-} ${client_ids[*]/#/client-} (partition '${ns}')"
echo "make-pki.sh: wrote CA, identities (coordinator worker client), signed governance and permissions, and configurations to $out"
