"""Fixtures of the GVS tests (builders live in gvs_helpers.py)."""

from gvs_helpers import pcc_soft, soft_arm  # noqa: F401 - re-exported fixtures
