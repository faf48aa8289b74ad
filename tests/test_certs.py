"""``fleet certs`` through the ``cryptography`` package: the files, modes and X.509 extensions the
``openssl`` commands made before (EC P-256; the CA's basic constraints and key usage; leaves with
serverAuth and clientAuth; subject alternative names on the router's), and no ``openssl`` needed.
(tests/test_multihost.py runs mutual TLS with them.)"""

from __future__ import annotations

import ipaddress
import socket
import stat
import subprocess
import sys
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, ExtensionOID

from fleet.tools.access.certs import make_certs
from fleet.tools.access.names import identities

ROOT = Path(__file__).resolve().parents[1]


def load(path: Path) -> x509.Certificate:
    return x509.load_pem_x509_certificate(path.read_bytes())


def ext(cert: x509.Certificate, oid: x509.ObjectIdentifier) -> x509.Extension[x509.ExtensionType]:
    return cert.extensions.get_extension_for_oid(oid)


def test_the_ca_and_the_leaves_carry_the_extensions_rustls_checks(tmp_path):
    folder = tmp_path / "run"
    written = make_certs(folder, identities(["r1"], bridge=False), hosts=["10.201.0.1", "fleet.example"])
    assert stat.S_IMODE(folder.stat().st_mode) == 0o700
    assert sorted(p.name for p in folder.iterdir()) == sorted(p.name for p in written)
    assert all(stat.S_IMODE(p.stat().st_mode) == 0o600 for p in written)

    ca = load(folder / "ca.pem")
    assert ca.subject == ca.issuer and ca.subject.rfc4514_string() == "CN=searchfleet development CA"
    bc = ext(ca, ExtensionOID.BASIC_CONSTRAINTS)
    assert bc.critical and bc.value.ca  # type: ignore[attr-defined]
    ku = ext(ca, ExtensionOID.KEY_USAGE)
    assert ku.critical and ku.value.key_cert_sign and ku.value.crl_sign  # type: ignore[attr-defined]
    assert not ku.value.digital_signature  # type: ignore[attr-defined]
    ca.verify_directly_issued_by(ca)

    for pem in sorted(folder.glob("*.pem")):
        cert = load(pem)
        key = serialization.load_pem_private_key(pem.with_suffix(".key").read_bytes(), None)
        assert isinstance(key, ec.EllipticCurvePrivateKey) and key.curve.name == "secp256r1"
        assert pem.with_suffix(".key").read_text().startswith("-----BEGIN PRIVATE KEY-----")  # PKCS#8
        assert cert.public_key() == key.public_key()
        if pem.name == "ca.pem":
            continue
        cert.verify_directly_issued_by(ca)
        assert cert.subject.rfc4514_string() == f"CN={pem.stem}"
        bc = ext(cert, ExtensionOID.BASIC_CONSTRAINTS)
        assert bc.critical and not bc.value.ca  # type: ignore[attr-defined]
        ku = ext(cert, ExtensionOID.KEY_USAGE)
        assert ku.critical and ku.value.digital_signature and ku.value.key_encipherment  # type: ignore[attr-defined]
        assert not ku.value.key_cert_sign  # type: ignore[attr-defined]
        eku = ext(cert, ExtensionOID.EXTENDED_KEY_USAGE).value
        assert set(eku) == {ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH}  # type: ignore[arg-type]
        san = ext(cert, ExtensionOID.SUBJECT_ALTERNATIVE_NAME).value
        dns = san.get_values_for_type(x509.DNSName)  # type: ignore[attr-defined]
        ips = san.get_values_for_type(x509.IPAddress)  # type: ignore[attr-defined]
        if pem.name == "router.pem":
            assert set(dns) == {"localhost", socket.gethostname(), "fleet.example"}
            assert set(ips) == {ipaddress.ip_address("127.0.0.1"), ipaddress.ip_address("10.201.0.1")}
        else:
            assert (dns, ips) == ([pem.stem], [])


def test_fleet_certs_needs_no_openssl_command(tmp_path):
    """The command with a PATH that has no openssl on it."""
    empty = tmp_path / "bin"
    empty.mkdir()
    proc = subprocess.run(
        [sys.executable, "-m", "fleet", "certs", str(tmp_path / "c"), "--robots", "r1,r2"],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
        env={"PATH": str(empty), "PYTHONPATH": str(ROOT)},
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith(
        "wrote 14 files to "
    )  # CA, router, launcher, recorder, simserver, r1, r2: a pair each
    assert (tmp_path / "c" / "controller-r2.pem").is_file()
