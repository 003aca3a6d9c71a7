"""STANAG 4586 Ed. 3 CCISM gateway: ADatP-3 tasking, CRD plans, DLI upload, EG0601 KLV."""

__version__ = "0.1.0"
