"""The Gymnasium, PettingZoo and vector views over the batched core; none imports torch."""
