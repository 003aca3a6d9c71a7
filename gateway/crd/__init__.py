"""CRD mission plans: the project's core CRD reconstruction plus the STANAG 4586 UAS custom
tags (Annex B Appendix 2 Attachment B2-4), QGroundControl / Mission Planner import.

Entry points: :func:`load_string`, :func:`load_file`, :func:`dump_string`, :func:`dump_file`,
:func:`check_safe`, :mod:`gateway.crd.validate`, :mod:`gateway.crd.interop`. See docs/crd.md.
"""

from ._common import NS, SCHEMA_VERSION
from ._xml import DEFAULT_LIMITS, Limits, check_safe
from .reader import load_file, load_string
from .writer import actm_problems, dump_bytes, dump_file, dump_string

__all__ = [
    "DEFAULT_LIMITS",
    "NS",
    "SCHEMA_VERSION",
    "Limits",
    "actm_problems",
    "check_safe",
    "dump_bytes",
    "dump_file",
    "dump_string",
    "load_file",
    "load_string",
]
