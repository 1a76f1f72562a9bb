"""External task files: parsing, the errors that name what is wrong, the digest, the selection."""

import hashlib
import pathlib
import unittest

from cursus import tasks

EXAMPLES = pathlib.Path(__file__).resolve().parent.parent / "examples"
GOOD = """# a comment
format = "cursus-external-tasks"
version = 1
domain = "frozenlake"
domain-version = 1
sources = ["open-4x4", "holes-4x4"]
target-training = ["lake-8x8"]
target-test = ["lake-8x8"]
[settings]
anything = "you like"
"""


class TaskFileTest(unittest.TestCase):
    def test_a_good_file_parses(self):
        task_set = tasks.parse(GOOD, "lake.toml")
        self.assertEqual(task_set.domain, "frozenlake")
        self.assertEqual(task_set.domain_version, 1)
        self.assertEqual(task_set.sources, ("open-4x4", "holes-4x4"))
        self.assertEqual(task_set.target_training, ("lake-8x8",))
        self.assertEqual(task_set.settings, {"anything": "you like"})

    def test_the_shipped_examples_parse(self):
        files = sorted(EXAMPLES.glob("*/tasks*.toml"))
        self.assertGreaterEqual(len(files), 2)
        for path in files:
            with self.subTest(path.name):
                tasks.parse(path.read_text(), str(path))

    def test_errors_name_the_file_and_the_problem(self):
        cases = {
            "not valid TOML": GOOD.replace("version = 1", "version = "),
            "the first statement must be format": GOOD.replace('format = "cursus-external-tasks"\n', "")
            + 'format = "cursus-external-tasks"\n',
            "format is 'other'": GOOD.replace('"cursus-external-tasks"', '"other"'),
            "version must be 1": GOOD.replace("version = 1\n", "version = 2\n"),
            "unknown field(s) extra": GOOD.replace("[settings]", "extra = 1\n[settings]"),
            "domain-version must be an integer": GOOD.replace("domain-version = 1", 'domain-version = "1"'),
            "is not a task name": GOOD.replace('"holes-4x4"', '"holes 4x4"'),
            "a task name repeats": GOOD.replace('"holes-4x4"', '"open-4x4"'),
            "target-training must be a non-empty list": GOOD.replace(
                'target-training = ["lake-8x8"]', "target-training = []"
            ),
        }
        for reason, content in cases.items():
            with self.subTest(reason):
                with self.assertRaises(tasks.TaskFileError) as raised:
                    tasks.parse(content, "lake.toml")
                message = str(raised.exception)
                self.assertTrue(message.startswith("lake.toml: "), message)
                self.assertIn(reason, message)

    def test_the_digest_hashes_the_domain_a_nul_and_the_content(self):
        self.assertEqual(
            tasks.content_digest("frozenlake", GOOD), hashlib.sha256(b"frozenlake\0" + GOOD.encode()).hexdigest()
        )
        self.assertNotEqual(tasks.content_digest("frozenlake", GOOD), tasks.content_digest("frozenlake", GOOD + " "))

    def test_a_selection_orders_the_sources_and_names_unknown_ones(self):
        task_set = tasks.parse(GOOD, "lake.toml")
        self.assertEqual(tasks.select(task_set, ["holes-4x4", "open-4x4"]).sources, ("holes-4x4", "open-4x4"))
        with self.assertRaises(tasks.TaskFileError) as raised:
            tasks.select(task_set, ["ice"])
        self.assertIn("ice", str(raised.exception))


if __name__ == "__main__":
    unittest.main()
