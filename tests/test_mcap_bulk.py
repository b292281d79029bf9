"""The bulk MCAP writer against mcap's own Writer: the same calls make the same bytes (random runs of
schemas, channels, metadata, message batches and flushes, chunks small enough to split batches),
and mcap's reader gives every message back as it went in."""

import io

from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from zenswarm.runtime.mcap_bulk import BulkWriter

times = st.integers(0, 2**63 - 1)
message = st.tuples(st.integers(0, 2**32 - 1), times, times, st.binary(max_size=90))
step = st.one_of(
    st.tuples(st.just("schema"), st.text(max_size=8), st.binary(max_size=20)),
    st.tuples(st.just("channel"), st.text(max_size=8), st.dictionaries(st.text(max_size=4), st.text(max_size=4), max_size=2)),
    st.tuples(st.just("metadata"), st.text(max_size=6), st.dictionaries(st.text(max_size=4), st.text(max_size=4), max_size=2)),
    st.tuples(st.just("batch"), st.lists(st.tuples(st.integers(0, 50), message), max_size=40)),
    st.tuples(st.just("flush"),),
)


def _play(steps, chunk_size: int, compression: str):
    """The same run through both writers: (mcap's bytes, ours, the messages as (channel, seq, log, pub, data))."""
    theirs_out, ours_out = io.BytesIO(), io.BytesIO()
    theirs = Writer(theirs_out, chunk_size=chunk_size,
                    compression=CompressionType.LZ4 if compression == "lz4" else CompressionType.NONE)
    ours = BulkWriter(ours_out, chunk_size=chunk_size, compression=compression)
    theirs.start("ros2", "zenswarm")
    ours.start("ros2", "zenswarm")
    schema = theirs.register_schema("s", "ros2msg", b"int64 a\n")
    assert ours.register_schema("s", "ros2msg", b"int64 a\n") == schema
    channels = [theirs.register_channel("/first", "cdr", schema, {})]
    assert ours.register_channel("/first", "cdr", schema, {}) == channels[0]
    sent = []
    for op, *args in steps:
        if op == "schema":
            assert theirs.register_schema(args[0], "ros2msg", args[1]) == ours.register_schema(args[0], "ros2msg", args[1])
        elif op == "channel":
            cid = theirs.register_channel(args[0], "cdr", schema, args[1])
            assert ours.register_channel(args[0], "cdr", schema, args[1]) == cid
            channels.append(cid)
        elif op == "metadata":
            theirs.add_metadata(args[0], args[1])
            ours.add_metadata(args[0], args[1])
        elif op == "batch":
            batch = [(channels[k % len(channels)], *m) for k, m in args[0]]
            for cid, seq, log, pub, data in batch:
                theirs.add_message(cid, log_time=log, data=data, publish_time=pub, sequence=seq)
            ours.add_messages(*(list(col) for col in zip(*batch)) if batch else ([], [], [], [], []))
            sent += batch
        else:
            theirs.flush()
            ours.flush()
    theirs.finish()
    ours.finish()
    return theirs_out.getvalue(), ours_out.getvalue(), sent


@settings(max_examples=150, deadline=None)
@given(st.lists(step, max_size=12), st.sampled_from([64, 300, 1 << 20]), st.sampled_from(["lz4", ""]))
def test_the_same_calls_make_the_same_file_as_mcaps_writer(steps, chunk_size, compression):
    theirs, ours, sent = _play(steps, chunk_size, compression)
    assert ours == theirs
    reader = make_reader(io.BytesIO(ours))
    got = [(c.id, m.sequence, m.log_time, m.publish_time, m.data) for _, c, m in reader.iter_messages(log_time_order=False)]
    assert got == sent
    assert reader.get_summary().statistics.message_count == len(sent)


def test_a_batch_that_overflows_a_chunk_is_split_where_mcaps_writer_splits_it():
    steps = [("batch", [(0, (k, k, k, bytes(50)))for k in range(30)]), ("flush",),
             ("batch", [(0, (k, 100 + k, k, bytes(k))) for k in range(30)])]
    theirs, ours, _ = _play(steps, 400, "lz4")
    assert ours == theirs
    assert len(make_reader(io.BytesIO(ours)).get_summary().chunk_indexes) > 5
