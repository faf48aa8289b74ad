"""The live Foxglove tap: one process that watches a run on the bus and serves its views to Foxglove.

    python -m fleet.tools.taps.foxglove_tap --config C --run-id ID --connect EP [--port 8765] [--host H]

Like the rerun bridge (:mod:`fleet.tools.taps.bridge`) it is one more zenoh client of the run's router
with an identity of its own (``foxglove/live``, which reads the run and queries its map and nothing
else, :mod:`fleet.tools.access.security`): it subscribes to the clock, the truth, every robot's sense
and cloud, watches the run's liveliness tokens and fetches the map once the simulator is up. It builds
the same view records as the recorder (:class:`fleet.tools.observe.views.ViewBuilder`: the same
channels, schemas and bytes as the MCAP's ``view/...`` channels) and serves them with foxglove-sdk's
WebSocket server (:class:`fleet.tools.formats.foxglove_live.LiveServer`): open Foxglove, "Open
connection", ``ws://127.0.0.1:8765``.

The server is up, and every channel advertised, before the tap declares its liveliness token, and the
launcher starts the simulator only after that token, so a client connected from the start misses no
view tick. The run ends for this tap as for the bridge: every robot's last cloud is in, or the senders
have left and the bus has gone quiet (or SIGTERM); the server then stops.
"""

from __future__ import annotations

import logging
import sys

from google.protobuf.message import Message as ProtoMessage

from fleet.bus import Bus, ZenohBus
from fleet.config import ConfigError, FleetConfig, load_config
from fleet.keys import FOXGLOVE, Keys
from fleet.proc import EXIT_CONFIG, StopFlag, base_parser, run_main, setup_logging
from fleet.tools.formats.foxglove_live import DEFAULT_PORT, LiveServer
from fleet.tools.observe.views import ViewBuilder, ViewParams, view_schemas
from fleet.tools.taps.tap import ViewerTap


class FoxgloveTap(ViewerTap):
    """Every message of a run turned into view records and handed to a :class:`LiveServer`."""

    def __init__(
        self,
        cfg: FleetConfig,
        keys: Keys,
        bus: Bus,
        server: LiveServer,
        log: logging.Logger,
        stop: StopFlag,
    ) -> None:
        super().__init__(keys, bus, log, stop, FOXGLOVE)
        self.cfg = cfg
        self.server = server
        self.views = ViewBuilder(ViewParams.from_config(cfg))

    def subscriptions(self) -> list[str]:
        k = self.keys
        return [k.clock, k.truth, k.all_robots("sense"), k.all_robots("cloud")]

    def on_message(self, rel: str, decoded: ProtoMessage, payload: bytes) -> None:
        self.server.log(self.views.take(rel, decoded))

    def on_joined(self, role: str, ident: str) -> None:
        self.server.log(self.views.process_joined(role, ident))

    def on_left(self, role: str, ident: str) -> None:
        self.server.log(self.views.process_left(role, ident))

    def on_map(self, payload: bytes) -> None:
        self.server.log([self.views.map_view(payload)])

    def finish(self) -> None:
        self.server.log(self.views.finish())

    def report(self) -> None:
        self.log.info(
            "served %d view messages on port %d (dropped %d malformed, %d unbelievable)",
            self.server.sent,
            self.server.port,
            self.tap.malformed,
            self.tap.rejected,
        )


def main() -> int:
    parser = base_parser(
        "fleet.tools.taps.foxglove_tap", "Searchfleet Foxglove tap: serve a run's views to Foxglove live"
    )
    parser.add_argument("--port", type=int, default=DEFAULT_PORT, help="WebSocket port (0: a free one)")
    parser.add_argument("--host", default="127.0.0.1", help="address the server listens on")
    args = parser.parse_args()
    log = setup_logging("foxglove", args.log_level)
    try:
        cfg = load_config(args.config, check_map=False)
        keys = Keys(args.run_id)
    except (ConfigError, ValueError) as exc:
        print(exc, file=sys.stderr, flush=True)
        return EXIT_CONFIG
    try:
        server = LiveServer(
            view_schemas(cfg.robot_ids, ViewParams.from_config(cfg).target_ids),
            port=args.port,
            host=args.host,
            name=args.run_id,
        )
    except RuntimeError as exc:  # the port is taken, or the address is not this machine's
        print(
            f"--foxglove {args.port}: the WebSocket server did not start: {exc}", file=sys.stderr, flush=True
        )
        return EXIT_CONFIG
    log.info("serving the run to Foxglove on ws://%s:%d", args.host, server.port)
    stop = StopFlag().install()
    try:
        with ZenohBus(args.connect) as bus:
            return FoxgloveTap(cfg, keys, bus, server, log, stop).run()
    finally:
        server.close()


if __name__ == "__main__":
    run_main(main)
