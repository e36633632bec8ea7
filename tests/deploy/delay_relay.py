"""A TCP relay that delays every byte by a fixed time in each direction: netem's stand-in.

    python tests/deploy/delay_relay.py LISTEN_HOST:PORT TARGET_HOST:PORT --delay-ms 20

Kernels built without sch_netem (``tc qdisc add ... netem`` answers "Specified qdisc kind is unknown")
cannot add latency to a link, so the two-machine test puts this relay on the path instead. It starts
with no delay; SIGUSR1 switches the delay on, SIGUSR2 off. Each chunk read is written to the other side
``delay`` after it arrived and in order, which is what a longer cable does (bandwidth is untouched).
The bytes pass through unchanged, so TLS stays end to end.
"""

from __future__ import annotations

import argparse
import asyncio
import logging
import signal
import sys
from collections.abc import Sequence

log = logging.getLogger("delay_relay")
CHUNK_BYTES = 64 * 1024


class Relay:
    def __init__(self, target: tuple[str, int], delay_s: float) -> None:
        self.target = target
        self.configured_delay_s = delay_s
        self.delay_s = 0.0

    async def pump(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        loop = asyncio.get_running_loop()
        queue: asyncio.Queue[tuple[float, bytes] | None] = asyncio.Queue()

        async def read() -> None:
            while chunk := await reader.read(CHUNK_BYTES):
                queue.put_nowait((loop.time() + self.delay_s, chunk))
            queue.put_nowait(None)

        async def write() -> None:
            while (item := await queue.get()) is not None:
                due, chunk = item
                await asyncio.sleep(max(0.0, due - loop.time()))
                writer.write(chunk)
                await writer.drain()

        try:
            await asyncio.gather(read(), write())
        except (ConnectionError, asyncio.IncompleteReadError) as exc:
            log.info("connection closed: %s", exc)
        finally:
            writer.close()

    async def handle(self, client_reader: asyncio.StreamReader, client_writer: asyncio.StreamWriter) -> None:
        try:
            server_reader, server_writer = await asyncio.open_connection(*self.target)
        except OSError as exc:
            log.warning("cannot reach %s:%d: %s", *self.target, exc)
            client_writer.close()
            return
        try:
            await asyncio.gather(
                self.pump(client_reader, server_writer), self.pump(server_reader, client_writer)
            )
        except asyncio.CancelledError:
            log.info("relay stopping: connection dropped")  # SIGTERM: end quietly, not as a failed task


def parse_address(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    return host, int(port)


async def serve(listen: tuple[str, int], relay: Relay) -> None:
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()

    def set_delay(delay_s: float) -> None:
        relay.delay_s = delay_s
        log.info("delay now %.0f ms each way", delay_s * 1000)

    loop.add_signal_handler(signal.SIGUSR1, set_delay, relay.configured_delay_s)
    loop.add_signal_handler(signal.SIGUSR2, set_delay, 0.0)
    loop.add_signal_handler(signal.SIGTERM, stop.set)
    server = await asyncio.start_server(relay.handle, *listen)
    log.info("relaying %s:%d to %s:%d", *listen, *relay.target)
    async with server:
        await stop.wait()


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("listen", help="HOST:PORT to listen on")
    parser.add_argument("target", help="HOST:PORT to relay to")
    parser.add_argument(
        "--delay-ms", type=float, required=True, help="one-way delay that SIGUSR1 switches on"
    )
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    asyncio.run(serve(parse_address(args.listen), Relay(parse_address(args.target), args.delay_ms / 1000)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
