#!/usr/bin/env python3
"""Independent check of a genswarms recording with the PyPI `mcap` reader.

Reads the file with CRC validation, validates every JSON message against the JSON Schema
embedded for its channel, and prints a JSON report on stdout:

    {"complete": true, "messages": {"/swarm/points": 101, ...},
     "ticks": {"0": [0, 1, ...]}, "transition_ticks": {"1": [1, 2, ...]},
     "hold_ticks": {"0": [101, 102, ...]},
     "schema_errors": [], "metadata": {...}, "error": null}

("transition_ticks": the steps of transition mode's flight into each episode, before its X_T;
"hold_ticks": the copies of each episode's final frame held after it in that mode.)

With --truncated the file may lack its summary and footer (a killed monitor): it is read
record by record up to the last complete one. Exit code 0 when the file reads and every
message validates, 1 otherwise, 2 on bad usage.
"""

import argparse
import json
import sys
from collections import Counter, defaultdict

import jsonschema
from mcap.reader import make_reader
from mcap.records import Channel, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader


def check(path, truncated):
    report = {
        "complete": False,
        "messages": {},
        "ticks": {},
        "transition_ticks": {},
        "hold_ticks": {},
        "schema_errors": [],
        "metadata": {},
        "error": None,
    }
    schemas, channels, validators = {}, {}, {}
    counts = Counter()
    ticks = defaultdict(list)
    transition_ticks = defaultdict(list)
    hold_ticks = defaultdict(list)

    def on_message(channel, message):
        counts[channel.topic] += 1
        try:
            doc = json.loads(message.data)
        except ValueError as e:
            report["schema_errors"].append(f"{channel.topic}#{message.sequence}: not JSON: {e}")
            return
        validator = validators.get(channel.schema_id)
        if validator is None:
            schema = json.loads(schemas[channel.schema_id].data)
            cls = jsonschema.validators.validator_for(schema, default=jsonschema.Draft7Validator)
            validator = validators[channel.schema_id] = cls(schema)
        errors = list(validator.iter_errors(doc))
        if errors:
            report["schema_errors"].append(
                f"{channel.topic}#{message.sequence}: {errors[0].message}"
            )
        if channel.topic == "/swarm/metrics":
            if doc.get("transition"):
                into = transition_ticks
            elif doc.get("hold"):
                into = hold_ticks
            else:
                into = ticks
            into[str(doc["episode"])].append(doc["tick"])

    footer = False
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f, validate_crcs=True).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    on_message(channels[record.channel_id], record)
                elif isinstance(record, Metadata):
                    report["metadata"][record.name] = dict(record.metadata)
                elif isinstance(record, Footer):
                    footer = True
        except Exception as e:  # a truncated tail, a CRC mismatch, a malformed record
            report["error"] = f"{type(e).__name__}: {e}"
    if footer and report["error"] is None:
        # A complete file must also read through its summary and index, as Foxglove does.
        with open(path, "rb") as f:
            try:
                reader = make_reader(f, validate_crcs=True)
                indexed = sum(1 for _ in reader.iter_messages())
                if indexed != sum(counts.values()):
                    report["error"] = f"index lists {indexed} messages, stream has {sum(counts.values())}"
                else:
                    report["complete"] = True
            except Exception as e:
                report["error"] = f"summary/index: {type(e).__name__}: {e}"
    elif not truncated and report["error"] is None:
        report["error"] = "no footer: the file was not finalised"

    report["messages"] = dict(counts)
    report["ticks"] = {k: sorted(v) for k, v in ticks.items()}
    report["transition_ticks"] = {k: sorted(v) for k, v in transition_ticks.items()}
    report["hold_ticks"] = {k: sorted(v) for k, v in hold_ticks.items()}
    return report


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mcap")
    ap.add_argument("--truncated", action="store_true", help="the file may lack summary and footer")
    args = ap.parse_args()
    report = check(args.mcap, args.truncated)
    json.dump(report, sys.stdout, indent=1)
    print()
    ok = report["error"] is None and not report["schema_errors"]
    if args.truncated:
        ok = not report["schema_errors"] and sum(report["messages"].values()) > 0
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
