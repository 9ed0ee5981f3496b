"""Helpers of ``scripts/train_models.py``: data generation, networks, training, export."""
