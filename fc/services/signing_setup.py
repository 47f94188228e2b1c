"""SETUP_SIGNING (the spec's way to give a vehicle its key): honoured only on a link that signs
already, so only from a holder of the current key (a message that is not read-only reaches the
services only with a good signature): the new key replaces it, all zeros with timestamp 0 turn
signing off; in memory only (the key file is not rewritten). Without a key the FC refuses it:
anyone could otherwise lock the ground station out; start the FC with --signing-key."""
from __future__ import annotations

from .. import signing
from .base import R, Service


class Signing(Service):
    NAME = "signing"
    MESSAGES = {"SETUP_SIGNING": "setup"}

    said = None

    def tick(self, now):
        """The FC's own signing timestamp kept up with the clock, once a second; a signing state
        that could not be read or written said once (STATUSTEXT and the log)."""
        signing.refresh(self.mav)
        st = getattr(self.mav.signing, "state", None)
        err = st.error if st is not None else None
        if err and err != self.said:
            self.out.text(f"Signing state {err}: nothing stamped before this start is taken",
                          R.MAV_SEVERITY_INFO if st.missing else R.MAV_SEVERITY_WARNING)
        self.said = err
        return now + 1.0

    def setup(self, m, now):
        mav = self.mav
        if mav.signing.secret_key is None:
            self.out.text("SETUP_SIGNING refused: signing is set up with fcu --signing-key FILE",
                          R.MAV_SEVERITY_WARNING)
            return
        key = bytes(m.secret_key)
        if not any(key) and m.initial_timestamp == 0:
            self.out.text("Signing turned off by SETUP_SIGNING", R.MAV_SEVERITY_WARNING)
            s = mav.signing
            s.secret_key, s.sign_outgoing, s.allow_unsigned_callback = None, False, None
            return
        s = mav.signing
        state, streams, own = getattr(s, "state", None), dict(s.stream_timestamps), s.timestamp
        signing.enable(mav, key)
        s.state, s.stream_timestamps, s.floor = state, streams, getattr(s, "floor", 0)
        s.timestamp = max(own, min(m.initial_timestamp, signing.now_timestamp() + signing.FUTURE_MAX))
        self.out.text("Signing key replaced by SETUP_SIGNING")
