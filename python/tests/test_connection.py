"""The client stub made from the service descriptor: every call of the proto, each with its
streaming kind, over a real gRPC server in this process (blocking and asyncio channels)."""

import asyncio
import unittest
from concurrent import futures

import grpc

from cursus._proto import cursus_pb2 as pb
from cursus.connection import SERVICE, CoordinatorStub


def serve():
    """A server answering Register, FetchPolicy (two chunks) and SubmitResult (the chunk count)."""

    def register(request, context):
        return pb.RegisterReply(worker_id=f"id-{request.worker_name}", protocol_version=7)

    def fetch_policy(request, context):
        yield pb.PolicyChunk(data=request.digest.encode())
        yield pb.PolicyChunk(data=b"end")

    def submit_result(chunks, context):
        return pb.SubmitResultReply(accepted=sum(1 for _ in chunks) == 3)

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


if __name__ == "__main__":
    unittest.main()
