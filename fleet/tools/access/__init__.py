"""Who may say what on the router: one identity per process per run, and the router's access control.

``security`` makes the identities (usrpwd credentials or mTLS certificates) and the router's ACL from
``fleet.keys``; ``certs`` writes a development CA and certificates for runs across machines
(``fleet certs``).
"""
