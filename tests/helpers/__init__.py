"""Helpers shared by the test modules (scene generators, hand-built results).

Importable as ``helpers`` because tests/conftest.py puts tests/ on ``sys.path``.
"""
