"""MCAP storage in the rosbag2 (Jazzy) layout: writers, the robust reader, the bulk CDR codec.

`BagWriter` (writer.py) records through the mcap library's Writer; `BulkWriter`
(bulk_writer.py) is replay's writer for records built in bulk; `BagReader` (reader.py) reads
any valid MCAP file. layout.py holds the rosbag2 layout both writers follow, recording_file.py
what they share (the `.part` naming, errors as state, finishing).
"""

from piston_vib_ros.bag.bulk_writer import BulkWriter
from piston_vib_ros.bag.layout import DEFAULT_CHUNK_SIZE, part_path
from piston_vib_ros.bag.reader import BagError, BagReader, ChannelInfo, Message, open_bag
from piston_vib_ros.bag.schemas import MessageSchema, SchemaError, message_schema
from piston_vib_ros.bag.writer import BagWriter

__all__ = [
    "DEFAULT_CHUNK_SIZE",
    "BagError",
    "BagReader",
    "BagWriter",
    "BulkWriter",
    "ChannelInfo",
    "Message",
    "MessageSchema",
    "SchemaError",
    "message_schema",
    "open_bag",
    "part_path",
]
