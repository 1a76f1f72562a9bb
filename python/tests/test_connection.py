"""The client stub made from the service descriptor: every call of the proto, each with its
streaming kind, over a real gRPC server in this process (blocking and asyncio channels); and
`ClientStream`, the results' call on the calling thread, with its fallback."""

import asyncio
import unittest
from concurrent import futures

import grpc

from cursus._proto import cursus_pb2 as pb
from cursus.connection import SERVICE, ClientStream, CoordinatorStub

RECEIVED = []  # the ResultChunk streams SubmitResult received, in order


def serve():
    """A server answering Register, FetchPolicy (two chunks) and SubmitResult (accepted if it had
    three chunks; NOT_FOUND for the job `gone`); SubmitResult records what it received."""

    def register(request, context):
        return pb.RegisterReply(worker_id=f"id-{request.worker_name}", protocol_version=7)

    def fetch_policy(request, context):
        yield pb.PolicyChunk(data=request.digest.encode())
        yield pb.PolicyChunk(data=b"end")

    def submit_result(chunks, context):
        chunks = list(chunks)
        RECEIVED.append(chunks)
        if chunks and chunks[0].header.job_id == "gone":
            context.abort(grpc.StatusCode.NOT_FOUND, "no such job")
        return pb.SubmitResultReply(accepted=len(chunks) == 3)

    handlers = {
        "Register": grpc.unary_unary_rpc_method_handler(
            register, pb.RegisterRequest.FromString, pb.RegisterReply.SerializeToString
        ),
        "FetchPolicy": grpc.unary_stream_rpc_method_handler(
            fetch_policy, pb.FetchPolicyRequest.FromString, pb.PolicyChunk.SerializeToString
        ),
        "SubmitResult": grpc.stream_unary_rpc_method_handler(
            submit_result, pb.ResultChunk.FromString, pb.SubmitResultReply.SerializeToString
        ),
    }
    server = grpc.server(futures.ThreadPoolExecutor(max_workers=2))
    server.add_generic_rpc_handlers((grpc.method_handlers_generic_handler(SERVICE.full_name, handlers),))
    port = server.add_insecure_port("127.0.0.1:0")
    server.start()
    return server, f"127.0.0.1:{port}"


def chunks():
    """A result: its header and two policy chunks."""
    return [pb.ResultChunk(header=pb.ResultHeader()), *(pb.ResultChunk(policy_data=part) for part in (b"a", b"b"))]


class CoordinatorStubTest(unittest.TestCase):
    def setUp(self):
        self.server, self.target = serve()

    def tearDown(self):
        self.server.stop(None)

    def test_every_call_of_the_service_is_an_attribute(self):
        with grpc.insecure_channel(self.target) as channel:
            stub = CoordinatorStub(channel)
            names = [method.name for method in SERVICE.methods]
            self.assertIn("PollWork", names)
            self.assertIn("HandBack", names)
            for name in names:
                self.assertTrue(callable(getattr(stub, name)), name)

    def test_each_streaming_kind_round_trips_on_a_blocking_channel(self):
        with grpc.insecure_channel(self.target) as channel:
            stub = CoordinatorStub(channel)
            reply = stub.Register(pb.RegisterRequest(worker_name="w"), timeout=10)
            self.assertEqual((reply.worker_id, reply.protocol_version), ("id-w", 7))
            data = [chunk.data for chunk in stub.FetchPolicy(pb.FetchPolicyRequest(digest="d1"), timeout=10)]
            self.assertEqual(data, [b"d1", b"end"])
            self.assertTrue(stub.SubmitResult(iter(chunks()), timeout=10).accepted)

    def test_a_client_stream_round_trips_on_an_asyncio_channel(self):
        async def submit():
            async with grpc.aio.insecure_channel(self.target) as channel:
                return await CoordinatorStub(channel).SubmitResult(iter(chunks()), timeout=10)

        self.assertTrue(asyncio.run(submit()).accepted)

    def test_a_call_the_server_lacks_fails_as_unimplemented(self):
        with grpc.insecure_channel(self.target) as channel:
            with self.assertRaises(grpc.RpcError) as raised:
                CoordinatorStub(channel).Leave(pb.LeaveRequest(), timeout=10)
            self.assertEqual(raised.exception.code(), grpc.StatusCode.UNIMPLEMENTED)


def serialized(messages):
    return iter([message.SerializeToString() for message in messages])


class ClientStreamTest(unittest.TestCase):
    def setUp(self):
        self.server, self.target = serve()
        self.channel = grpc.insecure_channel(self.target)
        RECEIVED.clear()

    def tearDown(self):
        self.channel.close()
        self.server.stop(None)

    def streams(self):
        """The call on the calling thread, and the blocking stub's fallback."""
        direct = ClientStream(self.channel, "SubmitResult")
        self.assertIsNotNone(direct.layer, "grpcio's Cython layer was not found")
        fallback = ClientStream(self.channel, "SubmitResult")
        fallback.layer = None
        return {"direct": direct, "fallback": fallback}

    def test_every_message_arrives_in_order_and_the_reply_comes_back(self):
        for label, stream in self.streams().items():
            with self.subTest(label):
                RECEIVED.clear()
                reply = stream(serialized(chunks()), metadata=(("authorization", "Bearer t"),), timeout=10)
                self.assertTrue(reply.accepted)
                self.assertEqual(RECEIVED, [chunks()])

    def test_one_message_alone_is_sent_with_the_close(self):
        for label, stream in self.streams().items():
            with self.subTest(label):
                RECEIVED.clear()
                only = [pb.ResultChunk(header=pb.ResultHeader(job_id="j", error="failed"))]
                self.assertFalse(stream(serialized(only), metadata=(), timeout=10).accepted)
                self.assertEqual(RECEIVED, [only])

    def test_many_messages_go_one_after_the_other(self):
        # 40 chunks of 100 kB: each is sent once the one before is.
        many = [pb.ResultChunk(header=pb.ResultHeader(job_id="j"))]
        many += [pb.ResultChunk(policy_data=bytes([index]) * 100_000) for index in range(40)]
        for label, stream in self.streams().items():
            with self.subTest(label):
                RECEIVED.clear()
                self.assertFalse(stream(serialized(many), metadata=(), timeout=10).accepted)
                self.assertEqual(RECEIVED, [many])

    def test_a_refusal_is_an_rpc_error_with_its_code_and_details(self):
        gone = [pb.ResultChunk(header=pb.ResultHeader(job_id="gone")), pb.ResultChunk(policy_data=b"x")]
        for label, stream in self.streams().items():
            with self.subTest(label):
                with self.assertRaises(grpc.RpcError) as raised:
                    stream(serialized(gone), metadata=(), timeout=10)
                self.assertEqual(raised.exception.code(), grpc.StatusCode.NOT_FOUND)
                self.assertEqual(raised.exception.details(), "no such job")

    def test_messages_that_fail_midway_cancel_the_call_and_raise_their_error(self):
        def failing():
            yield pb.ResultChunk(header=pb.ResultHeader(job_id="j")).SerializeToString()
            yield pb.ResultChunk(policy_data=b"a").SerializeToString()
            yield pb.ResultChunk(policy_data=b"b").SerializeToString()
            raise MemoryError("no room for the next chunk")

        stream = self.streams()["direct"]
        with self.assertRaises(MemoryError):
            stream(failing(), metadata=(), timeout=10)
        # The channel still serves the next call.
        self.assertTrue(stream(serialized(chunks()), metadata=(), timeout=10).accepted)

    def test_a_cython_layer_of_another_shape_falls_back_to_the_blocking_stub(self):
        class Other:
            def segregated_call(self, *arguments):
                raise TypeError("segregated_call() takes 11 arguments")

        stream = ClientStream(self.channel, "SubmitResult")
        stream.layer = (stream.layer[0], Other())
        self.assertTrue(stream(serialized(chunks()), metadata=(), timeout=10).accepted)
        self.assertIsNone(stream.layer)
        self.assertEqual(RECEIVED, [chunks()])

    def test_no_server_is_unavailable(self):
        with grpc.insecure_channel("127.0.0.1:1") as nowhere:
            direct, fallback = ClientStream(nowhere, "SubmitResult"), ClientStream(nowhere, "SubmitResult")
            fallback.layer = None
            for label, stream in (("direct", direct), ("fallback", fallback)):
                with self.subTest(label):
                    with self.assertRaises(grpc.RpcError) as raised:
                        stream(serialized(chunks()), metadata=(), timeout=10)
                    self.assertEqual(raised.exception.code(), grpc.StatusCode.UNAVAILABLE)


if __name__ == "__main__":
    unittest.main()
