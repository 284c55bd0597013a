#!/usr/bin/env bash
# tsmpc DDS Security material: deploy/security/init.sh DIR [--days N] [--domains MIN-MAX] [--regions V]
#
# Creates, with openssl only:
#   DIR/identity_ca.pem, DIR/permissions_ca.pem  the CA certificate (ECDSA P-256; one CA signs
#                                                identities and documents, the two files let a
#                                                deployment split them, see docs/security.md)
#   DIR/ca/ca.key                                the CA private key (keep it offline after init)
#   DIR/governance.xml + governance.smime        domain rules: join access control, discovery /
#                                                liveliness / RTPS protection and topic data ENCRYPT,
#                                                read and write access control on every topic
#   DIR/<id>/cert.pem key.pem                    one identity per service (CN=<id>, O=tsmpc)
#   DIR/<id>/permissions.xml + permissions.smime what <id> may publish/subscribe, signed by the CA
# for id in recorder estimator mpc-worker-1..V blender plant bridge tsmpcctl: V regions, the vertices
# of the deployment's model (default 4, deploy/models/qtw.yaml's; 1..64).
#
# Services use it with TSMPC_SECURITY_DIR=DIR (or --security-dir DIR); the identity is the
# service name (TSMPC_SECURITY_IDENTITY overrides). DIR holds private keys: never commit it
# (.gitignore ignores /deploy/security/out*/ and *.key), keep it mode 0700.
set -euo pipefail

usage() { echo "usage: $0 DIR [--days N] [--domains MIN-MAX] [--regions V]" >&2; exit 2; }
[[ $# -ge 1 ]] || usage
DIR=$1; shift
DAYS=365
DMIN=0; DMAX=232
REGIONS=4
while [[ $# -gt 0 ]]; do
  case $1 in
    --days) DAYS=${2:?}; shift 2 ;;
    --domains) DMIN=${2%-*}; DMAX=${2#*-}; shift 2 ;;
    --regions) REGIONS=${2:?}; shift 2 ;;
    *) usage ;;
  esac
done
if ! [[ $REGIONS =~ ^[1-9][0-9]*$ ]] || ((REGIONS > 64)); then
  echo "$0: --regions $REGIONS: the regions are the model's vertices, 1..64" >&2
  exit 2
fi
command -v openssl >/dev/null || { echo "$0: openssl not found" >&2; exit 1; }

# The instances of the deployment table (common/deploy/deployment.hpp).
WORKERS=()
for ((r = 1; r <= REGIONS; r++)); do WORKERS+=("mpc-worker-$r"); done
IDS=(recorder estimator "${WORKERS[@]}" blender plant bridge tsmpcctl)
umask 077
mkdir -p "$DIR/ca"
chmod 700 "$DIR"

# Validity of the permission grants: from one day ago (clock skew) to DAYS from now.
NOT_BEFORE=$(date -u -d '-1 day' +%Y-%m-%dT%H:%M:%S)
NOT_AFTER=$(date -u -d "+$DAYS days" +%Y-%m-%dT%H:%M:%S)

# --- CA (ECDSA P-256) -----------------------------------------------------------------------
if [[ ! -f $DIR/ca/ca.key ]]; then
  openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$DIR/ca/ca.key"
  openssl req -new -x509 -sha256 -key "$DIR/ca/ca.key" -out "$DIR/ca/ca.pem" -days "$DAYS" \
    -subj "/O=tsmpc/CN=tsmpc CA" \
    -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign,digitalSignature" 2>/dev/null
fi
umask 022
cp "$DIR/ca/ca.pem" "$DIR/identity_ca.pem"
cp "$DIR/ca/ca.pem" "$DIR/permissions_ca.pem"
chmod 644 "$DIR/identity_ca.pem" "$DIR/permissions_ca.pem"

sign() {  # sign IN OUT: S/MIME, clear text (what builtin Access-Permissions expects)
  openssl smime -sign -in "$1" -text -out "$2" -signer "$DIR/ca/ca.pem" -inkey "$DIR/ca/ca.key"
}

# --- governance ------------------------------------------------------------------------------
cat >"$DIR/governance.xml" <<EOF
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains><id_range><min>$DMIN</min><max>$DMAX</max></id_range></domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>ENCRYPT</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
          <data_protection_kind>ENCRYPT</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
EOF
sign "$DIR/governance.xml" "$DIR/governance.smime"

# --- permissions: "pub TOPIC [PARTITION...]" / "sub TOPIC [PARTITION...]" lines per identity ---
# What each identity writes and reads: the deployment table of common/deploy/deployment.hpp
# (tests/deploy checks these grants against it). LocalControl: a worker writes only in its
# region's partition (DDS permissions cannot restrict a key; the readers check that a sample's
# region is its writer's partition), its readers subscribe to every region's.
T=tsmpc
LOCAL_ALL="local_control"
for ((r = 1; r <= REGIONS; r++)); do LOCAL_ALL+=" region-$r"; done
rules_for() {
  local pub=() sub=()
  case $1 in
    recorder)     pub=(run_event run_diagnostic loop_batch)  # its READY and refusal events; the loop batches for observers
                  sub=(plant_state membership "$LOCAL_ALL" command controller_config run_event run_diagnostic run_info) ;;
    estimator)    pub=(membership run_event run_diagnostic)
                  sub=(plant_state run_event) ;;
    mpc-worker-*) pub=("local_control region-${1#mpc-worker-}" controller_config run_event run_diagnostic admin_request admin_reply)
                  sub=(plant_state run_event admin_request admin_reply) ;;
    blender)      pub=(command run_event run_diagnostic admin_request admin_reply)
                  sub=(membership "$LOCAL_ALL" run_event admin_request admin_reply) ;;
    plant)        pub=(plant_state run_info run_event run_diagnostic)
                  sub=(command run_event) ;;
    bridge)       pub=(run_event run_diagnostic)  # its READY and intrusion events; the live view only reads
                  sub=(loop_batch controller_config run_event run_diagnostic run_info admin_request admin_reply) ;;
    tsmpcctl)     pub=(admin_request)
                  sub=(admin_reply run_event run_info) ;;
  esac
  local t
  for t in "${pub[@]}"; do echo "pub $T/$t"; done
  for t in "${sub[@]}"; do echo "sub $T/$t"; done
}

criteria() {  # criteria pub|sub: one <publish>/<subscribe> element per rule of that kind
  local kind=$1 tag; shift
  [[ $kind == pub ]] && tag=publish || tag=subscribe
  while read -r k topic parts; do
    [[ $k == "$kind" ]] || continue
    echo "        <$tag>"
    echo "          <topics><topic>$topic</topic></topics>"
    if [[ -n $parts ]]; then
      echo -n "          <partitions>"
      for p in $parts; do echo -n "<partition>$p</partition>"; done
      echo "</partitions>"
    fi
    echo "        </$tag>"
  done
}

for id in "${IDS[@]}"; do
  mkdir -p "$DIR/$id"
  umask 077
  if [[ ! -f $DIR/$id/key.pem ]]; then
    openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$DIR/$id/key.pem"
  fi
  umask 022
  openssl req -new -sha256 -key "$DIR/$id/key.pem" -subj "/O=tsmpc/CN=$id" -out "$DIR/$id/cert.csr"
  openssl x509 -req -sha256 -in "$DIR/$id/cert.csr" -CA "$DIR/ca/ca.pem" -CAkey "$DIR/ca/ca.key" \
    -CAcreateserial -days "$DAYS" -out "$DIR/$id/cert.pem" \
    -extfile <(printf 'basicConstraints=CA:FALSE\nkeyUsage=critical,digitalSignature,keyAgreement\n') 2>/dev/null
  rm -f "$DIR/$id/cert.csr"
  rules=$(rules_for "$id")
  {
    cat <<EOF
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="$id">
      <subject_name>CN=$id,O=tsmpc</subject_name>
      <validity><not_before>$NOT_BEFORE</not_before><not_after>$NOT_AFTER</not_after></validity>
      <allow_rule>
        <domains><id_range><min>$DMIN</min><max>$DMAX</max></id_range></domains>
EOF
    criteria pub <<<"$rules"
    criteria sub <<<"$rules"
    cat <<EOF
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
EOF
  } >"$DIR/$id/permissions.xml"
  sign "$DIR/$id/permissions.xml" "$DIR/$id/permissions.smime"
done
rm -f "$DIR/ca/ca.srl"
echo "tsmpc security material in $DIR (CA valid $DAYS days; grants $NOT_BEFORE .. $NOT_AFTER UTC, domains $DMIN-$DMAX)"
