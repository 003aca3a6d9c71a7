"""EG0601 KLV metadata and STANAG 4609 MPEG-TS carriage."""

# --- ST 0601 codec (klv-codec) ---
from .batch import Columns as Columns
from .batch import PacketBatch as PacketBatch
from .batch import decode_columns as decode_columns
from .batch import encode_columns as encode_columns
from .st0102 import SecurityLocalSet as SecurityLocalSet
from .st0102 import classification_to_security as classification_to_security
from .st0102 import decode_security as decode_security
from .st0102 import encode_security as encode_security
from .st0102 import security_to_classification as security_to_classification
from .st0601 import ERROR as ERROR
from .st0601 import TAG_BY_KEY as TAG_BY_KEY
from .st0601 import TAGS as TAGS
from .st0601 import FrameRate as FrameRate
from .st0601 import Packet as Packet
from .st0601 import Problem as Problem
from .st0601 import Raw as Raw
from .st0601 import Sized as Sized
from .st0601 import UasDataset as UasDataset
from .st0601 import decode_packet as decode_packet
from .st0601 import encode_packet as encode_packet
from .st0601 import iter_packets as iter_packets
from .st0601 import split_packets as split_packets

# --- end ST 0601 codec ---
# --- MPEG-TS carriage, ST 1402 insertion, publishing (ts) ---
from .st1402 import InsertReport as InsertReport
from .st1402 import KlvInserter as KlvInserter
from .st1402 import KlvUnit as KlvUnit
from .st1402 import PacketForFrame as PacketForFrame
from .st1402 import insert_klv as insert_klv
from .st1402 import read_klv as read_klv
from .ts import TsDemuxer as TsDemuxer

# --- end MPEG-TS ---
