"""Seed derivation against values computed by the Rust functions (common/src/rng.rs mix_seed and
splitmix64, common/src/evaluation.rs's uses), run once with rustc on 2026-12-15."""

import unittest

from cursus import seeds


class SeedsTest(unittest.TestCase):
    def test_mix_seed_matches_rust(self):
        for (seed, value), expected in {
            (0, 0): 16294208416658607535,
            (1, 1): 10858953248184931039,
            (42, 1000): 9329825330964427899,
            (2**64 - 1, 7): 18029297710485026131,
            (123456789, 2): 3968519560911893148,
        }.items():
            self.assertEqual(seeds.mix_seed(seed, value), expected, (seed, value))

    def test_splitmix64_stream_matches_rust(self):
        state, first = seeds.splitmix64(0)
        _, second = seeds.splitmix64(state)
        self.assertEqual((first, second), (16294208416658607535, 7960286522194355700))

    def test_protocol_seeds_match_rust(self):
        self.assertEqual(seeds.configuration_seed(42, 0), 4293134991128913758)  # mix_seed(42, 1)
        self.assertEqual(seeds.target_seed(42, 0), 8905820122846314238)  # mix_seed(mix_seed(42, 1000), 0)
        self.assertEqual(seeds.target_seed(42, 1), 9538119400317060220)

    def test_repeated_scoring_seeds_match_rust(self):
        # common/src/evaluation.rs's scoring_seed(42, k), asserted there too.
        self.assertEqual(seeds.mix_seed(42, 1000 + (1 << 32)), 5857529110036730941)
        self.assertEqual(seeds.mix_seed(42, 1000 + (999 << 32)), 17327241635992840443)
        self.assertEqual(seeds.scoring_seed(42, 0, 0), seeds.target_seed(42, 0))
        self.assertEqual(seeds.scoring_seed(42, 1, 0), seeds.mix_seed(5857529110036730941, 0))
        self.assertEqual(seeds.scoring_seed(42, 1, 1), 18108168094315869943)


if __name__ == "__main__":
    unittest.main()
