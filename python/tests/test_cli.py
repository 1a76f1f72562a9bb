"""cursus-worker's checks: module:Class loading and the settings, each error naming what is wrong (exit 2)."""

import os
import subprocess
import sys
import tempfile
import unittest

from cursus import cli, config
from cursus.exits import CONFIGURATION, WorkerExit

BASE = {
    "coordinator": "http://127.0.0.1:1",
    "token": "t",
    "token_file": None,
    "tls_ca": None,
    "tls_domain": None,
    "name": None,
    "drain_grace": 30.0,
    "give_up_after": 300.0,
    "max_message_bytes": 4 << 20,
}


class CliTest(unittest.TestCase):
    def test_bad_module_class_specs_are_named(self):
        cases = {
            "nocolon": "must be module:Class",
            "no_such_module_xyz:Domain": "cannot import module `no_such_module_xyz`",
            "cursus.tasks:Missing": "has no `Missing`",
            "cursus.tasks:TaskSet": "is not a subclass of cursus.Domain",
        }
        for spec, reason in cases.items():
            with self.subTest(spec):
                with self.assertRaises(WorkerExit) as raised:
                    cli.load_domain(spec)
                self.assertEqual(raised.exception.code, CONFIGURATION)
                self.assertIn(reason, raised.exception.message)

    def test_settings_out_of_range_name_the_flag(self):
        for field, change in (
            ("coordinator:", {"coordinator": "127.0.0.1:1"}),
            ("token:", {"token": "with space"}),
            ("drain-grace:", {"drain_grace": -1.0}),
            ("give-up-after:", {"give_up_after": 0.0}),
            ("max-message-bytes:", {"max_message_bytes": 10}),
            ("name:", {"name": "a b"}),
            ("cannot read token file", {"token": None, "token_file": "/nonexistent/token"}),
        ):
            with self.subTest(field):
                with self.assertRaises(WorkerExit) as raised:
                    config.check_config(**{**BASE, **change})
                self.assertTrue(raised.exception.message.startswith(field), raised.exception.message)

    def test_the_token_file_is_read_and_trimmed(self):
        with tempfile.NamedTemporaryFile("w", delete=False) as file:
            file.write("  secret\n")
        try:
            checked = config.check_config(**{**BASE, "token": None, "token_file": file.name})
        finally:
            os.unlink(file.name)
        self.assertEqual(checked.token, "secret")

    def test_the_command_exits_2_on_a_bad_class(self):
        result = subprocess.run(
            [sys.executable, "-m", "cursus.cli", "--coordinator", "http://127.0.0.1:1", "nope_xyz:Domain"],
            check=False,
            capture_output=True,
            text=True,
            env={**os.environ, "CURSUS_TOKEN": "t"},
        )
        self.assertEqual(result.returncode, 2, result.stderr)
        self.assertIn("cannot import module `nope_xyz`", result.stderr)


if __name__ == "__main__":
    unittest.main()
