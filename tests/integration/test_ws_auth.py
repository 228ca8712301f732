"""WebSocket auth for browsers (api/events.md): the token as a `bearer.<token>` subprotocol next to
`okrobot.v1` (answered with `okrobot.v1`, never the token), single-use tickets from
POST /api/v1/events/ticket that expire, and `?access_token=` refused and kept out of the log."""

import asyncio
import json
import os
import sys
import time
import unittest

sys.path.insert(0, os.path.dirname(__file__))
import harness  # noqa: E402

import websockets  # noqa: E402
import websockets.exceptions  # noqa: E402  (a submodule: not loaded by the package import)

TOKEN = "s3cret-token"


class WsAuthTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        harness.require_binary(cls)
        cls.server = harness.ServerProcess(overrides=["auth.tokens=[%s]" % TOKEN]).start()

    @classmethod
    def tearDownClass(cls):
        cls.server.cleanup()

    def connect(self, path="/api/v1/events", **kwargs):
        return websockets.connect(self.server.ws_url(path), open_timeout=10, **kwargs)

    def assert_refused(self, path="/api/v1/events", **kwargs):
        async def run():
            with self.assertRaises(websockets.exceptions.InvalidStatusCode) as ctx:
                async with self.connect(path, **kwargs):
                    pass
            return ctx.exception.status_code
        self.assertEqual(asyncio.run(run()), 401)

    def hello_with(self, **kwargs):
        """Open, read hello, ping; return the subprotocol the server chose."""
        async def run():
            async with self.connect(**kwargs) as ws:
                self.assertEqual(json.loads(await asyncio.wait_for(ws.recv(), 10))["op"], "hello")
                await ws.send(json.dumps({"op": "ping"}))
                self.assertEqual(json.loads(await asyncio.wait_for(ws.recv(), 10))["op"], "pong")
                return ws.subprotocol
        return asyncio.run(run())

    def ticket(self, token=TOKEN):
        r = self.server.request("POST", "/api/v1/events/ticket", token=token)
        self.assertEqual(r.status, 201, r)
        self.assertEqual(r.headers.get("cache-control"), "no-store")
        return r.json()

    def test_bearer_subprotocol(self):
        chosen = self.hello_with(subprotocols=["okrobot.v1", "bearer." + TOKEN])
        self.assertEqual(chosen, "okrobot.v1")  # never the credential entry

    def test_wrong_bearer_subprotocol_refused(self):
        self.assert_refused(subprotocols=["okrobot.v1", "bearer.wrong"])
        self.assert_refused(subprotocols=["okrobot.v1"])
        self.assert_refused()

    def test_header_still_works(self):
        self.assertIsNone(self.hello_with(extra_headers={"Authorization": "Bearer " + TOKEN}))

    def test_ticket_is_single_use(self):
        body = self.ticket()
        self.assertRegex(body["ticket"], r"^[0-9a-f]{32}$")
        self.assertEqual(body["expires_in_s"], 30)
        self.assertEqual(body["subprotocols"], ["okrobot.v1", "ticket." + body["ticket"]])
        self.assertEqual(self.hello_with(subprotocols=body["subprotocols"]), "okrobot.v1")
        self.assert_refused(subprotocols=body["subprotocols"])  # used up

    def test_tickets_are_distinct_and_independent(self):
        a, b = self.ticket()["ticket"], self.ticket()["ticket"]
        self.assertNotEqual(a, b)
        self.hello_with(subprotocols=["okrobot.v1", "ticket." + b])
        self.hello_with(subprotocols=["okrobot.v1", "ticket." + a])

    def test_ticket_needs_auth(self):
        r = self.server.request("POST", "/api/v1/events/ticket")
        self.assertEqual(r.status, 401, r)
        self.assertEqual(r.json()["code"], "unauthorized")
        r = self.server.request("POST", "/api/v1/events/ticket", token="wrong")
        self.assertEqual(r.status, 401, r)

    def test_unknown_ticket_refused(self):
        self.assert_refused(subprotocols=["okrobot.v1", "ticket." + "0" * 32])

    def test_access_token_query_refused_and_redacted(self):
        self.assert_refused("/api/v1/events?access_token=" + TOKEN)
        r = self.server.request("GET", "/api/v1/events?access_token=" + TOKEN,
                                headers={"Upgrade": "websocket", "Connection": "Upgrade",
                                         "Sec-WebSocket-Key": "dGhlIHNhbXBsZSBub25jZQ==",
                                         "Sec-WebSocket-Version": "13"})
        self.assertEqual(r.status, 401)
        self.assertIn("access_token", r.json()["detail"])
        self.assertNotIn(TOKEN, r.body.decode())
        time.sleep(0.3)
        self.assertNotIn(TOKEN, self.server.log())


class TicketExpiryTest(unittest.TestCase):
    """Kept apart: it waits out the 30 s TTL."""

    def test_ticket_expires(self):
        harness.require_binary(self)
        with harness.ServerProcess(overrides=["auth.tokens=[%s]" % TOKEN]) as server:
            r = server.request("POST", "/api/v1/events/ticket", token=TOKEN)
            self.assertEqual(r.status, 201, r)
            protocols = r.json()["subprotocols"]
            time.sleep(31)

            async def run():
                with self.assertRaises(websockets.exceptions.InvalidStatusCode) as ctx:
                    async with websockets.connect(server.ws_url(), subprotocols=protocols, open_timeout=10):
                        pass
                return ctx.exception.status_code
            self.assertEqual(asyncio.run(run()), 401)


if __name__ == "__main__":
    harness.main()
