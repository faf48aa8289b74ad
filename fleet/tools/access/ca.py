"""The development CA of ``fleet certs``, made with the ``cryptography`` package (no ``openssl`` command).

:func:`write_ca_and_leaves` writes a CA and a key and certificate per leaf, as
:mod:`fleet.tools.access.certs` lays them out: EC P-256 keys in PKCS#8 PEM, each file created 0600;
X.509 v3 certificates signed with SHA-256, valid :data:`DAYS` days (and five minutes back, for clocks
a little apart), with the extensions rustls checks:

- the CA (common name ``searchfleet development CA``, self-signed): basic constraints CA (critical), key
  usage keyCertSign and cRLSign (critical), its subject key identifier;
- a leaf: basic constraints not a CA (critical), key usage digitalSignature and keyEncipherment
  (critical), extended key usage serverAuth and clientAuth, its subject alternative names (an IP address
  or a DNS name each), its subject key identifier and the CA's as the authority key identifier.
"""

from __future__ import annotations

import datetime
import ipaddress
import os
from collections.abc import Iterable, Sequence
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

DAYS = 30  # a development CA: short-lived on purpose
CA_NAME = "searchfleet development CA"


def _write(path: Path, data: bytes) -> None:
    """Write ``data`` to a new file made 0600 from the start (a key is never readable by others)."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(data)


def _key(path: Path) -> ec.EllipticCurvePrivateKey:
    key = ec.generate_private_key(ec.SECP256R1())
    pem = key.private_bytes(
        serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()
    )
    _write(path, pem)
    return key


def _sans(hosts: Iterable[str]) -> list[x509.GeneralName]:
    out: list[x509.GeneralName] = []
    for h in dict.fromkeys(hosts):
        try:
            out.append(x509.IPAddress(ipaddress.ip_address(h)))
        except ValueError:
            out.append(x509.DNSName(h))
    return out


def _name(common: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, common)])


def _usage(*, ca: bool) -> x509.KeyUsage:
    """keyCertSign and cRLSign for the CA; digitalSignature and keyEncipherment for a leaf."""
    return x509.KeyUsage(
        digital_signature=not ca,
        content_commitment=False,
        key_encipherment=not ca,
        data_encipherment=False,
        key_agreement=False,
        key_cert_sign=ca,
        crl_sign=ca,
        encipher_only=False,
        decipher_only=False,
    )


def _builder(
    subject: x509.Name, issuer: x509.Name, public: ec.EllipticCurvePublicKey
) -> x509.CertificateBuilder:
    now = datetime.datetime.now(datetime.UTC)
    return (
        x509.CertificateBuilder()
        .subject_name(subject)
        .issuer_name(issuer)
        .public_key(public)
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(minutes=5))  # a little clock skew between machines
        .not_valid_after(now + datetime.timedelta(days=DAYS))
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(public), critical=False)
    )


def write_ca_and_leaves(
    ca_pem: Path, ca_key_path: Path, leaves: Sequence[tuple[str, tuple[Path, Path], Sequence[str]]]
) -> list[Path]:
    """Write the CA to ``ca_pem`` and ``ca_key_path``, then for each ``(common name, (pem, key),
    subject alternative names)`` a leaf signed by it; returns every file written, in that order."""
    ca_key = _key(ca_key_path)
    ca_name = _name(CA_NAME)
    ca_cert = (
        _builder(ca_name, ca_name, ca_key.public_key())
        .add_extension(x509.BasicConstraints(ca=True, path_length=None), critical=True)
        .add_extension(_usage(ca=True), critical=True)
        .sign(ca_key, hashes.SHA256())
    )
    _write(ca_pem, ca_cert.public_bytes(serialization.Encoding.PEM))
    written = [ca_pem, ca_key_path]
    authority = x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key())
    for common, (pem, key_path), names in leaves:
        key = _key(key_path)
        cert = (
            _builder(_name(common), ca_name, key.public_key())
            .add_extension(authority, critical=False)
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(_usage(ca=False), critical=True)
            .add_extension(
                x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]),
                critical=False,
            )
            .add_extension(x509.SubjectAlternativeName(_sans(names)), critical=False)
            .sign(ca_key, hashes.SHA256())
        )
        _write(pem, cert.public_bytes(serialization.Encoding.PEM))
        written += [pem, key_path]
    return written
