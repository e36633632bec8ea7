"""Error replies and log lines stay bounded when a request carries 16 MiB of text.

Every such request once got no answer at all (the message was copied into ``ErrorReply.message``,
limited to 8,192 characters, so building the reply failed), and one grew a log by 16 MB.
"""

from __future__ import annotations

import logging
import sys
import time

import msgpack
import pytest

from sage.common import codec
from sage.common import schemas as s
from sage.common.bounded_text import MAX_LOG_RECORD_CHARS, MAX_MESSAGE_CHARS, BoundedFormatter, echo
from sage.common.config import ZenohConfig
from sage.common.errors import ErrorCode, RpcError, SageError
from sage.common.transport import Transport, open_session

HUGE = "x" * (16 << 20)


def test_sage_errors_and_echoes_are_cut() -> None:
    error = SageError(ErrorCode.BAD_REQUEST, f"no such prompt {HUGE}")
    assert len(error.message) < MAX_MESSAGE_CHARS + 40 and error.message.endswith("more characters)")
    assert len(echo(HUGE)) < 160 and echo("bed") == "'bed'"
    s.ErrorReply(code=int(error.code), name=error.code.name, message=error.message)  # builds


def test_log_records_with_huge_messages_and_tracebacks_are_cut() -> None:
    formatter = BoundedFormatter("%(levelname)s %(message)s")
    try:
        raise ValueError(HUGE)
    except ValueError:
        record = logging.LogRecord("t", logging.ERROR, __file__, 1, "failed on %s", (HUGE,), sys.exc_info())
    line = formatter.format(record)
    assert len(line) < MAX_LOG_RECORD_CHARS + 40 and line.startswith("ERROR failed on xxx")


@pytest.mark.slow
def test_every_16_mib_request_gets_an_error_reply(endpoint: str) -> None:
    server = open_session(ZenohConfig(listen=[endpoint]))
    client = open_session(ZenohConfig(connect=[endpoint]))
    served = Transport(server, "r1")

    def echo_back(request: s.MemoryQuery) -> s.Ack:
        echoed = request.prompt * (len(HUGE) // len(request.prompt))  # what a handler might build from it
        if request.top_k == 1:
            raise SageError(ErrorCode.BAD_REQUEST, f"unknown target {echoed}")
        raise ValueError(f"cannot parse {echoed}")  # an unexpected failure echoing the input

    served.serve("memory/query", s.MemoryQuery, echo_back)
    time.sleep(0.5)
    caller = Transport(client, "r1")
    try:
        payloads = {
            "handler's SageError": (1, "sage.MemoryQuery"),
            "handler's crash": (2, "sage.MemoryQuery"),
            "unknown schema": (1, "sage." + HUGE),
        }
        for what, (top_k, schema) in payloads.items():
            body = {"prompt": HUGE[:4000], "top_k": top_k}  # the schema bounds prompts; names are not
            if what == "unknown schema":
                body = {"prompt": "bed"}
            payload = msgpack.packb({"s": schema, "v": 1, "b": body})
            replies = list(client.get(caller.key("memory/query"), payload=payload, timeout=10))
            assert replies and replies[0].err is not None, what
            error = codec.decode(replies[0].err.payload.to_bytes(), s.ErrorReply)
            assert len(error.message) <= MAX_MESSAGE_CHARS + 40, what
        prompt = s.MemoryQuery.model_construct(prompt=HUGE, top_k=1, with_points=False)
        with pytest.raises(RpcError) as info:  # a prompt past the schema's bound is refused by the codec
            caller.call("memory/query", prompt, s.Ack, timeout_s=10)
        assert info.value.code == ErrorCode.INVALID and len(info.value.message) < MAX_MESSAGE_CHARS + 40
    finally:
        served.close()
        caller.close()
        client.close()
        server.close()
