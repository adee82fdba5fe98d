#!/usr/bin/python3
"""Writes the ROS 1 type name, md5sum and full message definition (as sent in the TCPROS connection header,
field `message_definition`) of the three message types the simulated Bebop uses, from the installed Debian
genpy modules, as JSON on stdout. tests/ros/msg_definitions.json is this script's output:

    /usr/bin/python3 tests/ros/dump_msgdefs.py > tests/ros/msg_definitions.json
"""
import json
import sys

from geometry_msgs.msg import TransformStamped, Twist
from std_msgs.msg import Empty

out = [
    {"type": m._type, "md5sum": m._md5sum, "message_definition": m._full_text}
    for m in (Twist, TransformStamped, Empty)
]
json.dump(out, sys.stdout, indent=2)
sys.stdout.write("\n")
