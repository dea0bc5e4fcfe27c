"""Lost-packet accounting (link/sequence.py): known answers worked out by hand."""

from asmc_offboard.link.sequence import SequenceTracker


def test_that_an_unbroken_sequence_across_the_wrap_loses_nothing():
    t = SequenceTracker()
    for seq in [250, 251, 252, 253, 254, 255, 0, 1, 2]:
        assert t.observe(1, 1, seq) == 0
    assert (t.lost, t.reordered, t.received) == (0, 0, 9)


def test_that_a_gap_across_the_wrap_counts_the_missing_packets():
    t = SequenceTracker()
    t.observe(1, 1, 254)
    assert t.observe(1, 1, 2) == 0          # a jump: not yet a loss
    assert t.observe(1, 1, 3) == 0
    assert t.observe(1, 1, 4) == 3          # the numbering went on from it: 255, 0, 1 missing
    assert t.lost == 3


def test_that_senders_are_counted_apart():
    t = SequenceTracker()
    # an autopilot (1, 1) and its camera (1, 100) interleave with their own numbering
    for a, b in [(10, 200), (11, 201), (12, 202)]:
        t.observe(1, 1, a)
        t.observe(1, 100, b)
    assert t.lost == 0
    for seq in (205, 206, 207):             # 203, 204 lost from the camera only
        t.observe(1, 100, seq)
    assert t.per_sender_lost == {(1, 100): 2}


def test_that_a_duplicate_or_late_packet_is_not_255_losses():
    t = SequenceTracker()
    t.observe(1, 1, 7)
    t.observe(1, 1, 8)
    assert t.observe(1, 1, 8) == 0          # repeated datagram
    assert t.observe(1, 1, 5) == 0          # late datagram
    assert t.observe(1, 1, 9) == 0          # the stream goes on where it was
    assert (t.lost, t.reordered) == (0, 2)
    assert t.lost >= 0


def test_that_a_forger_interleaving_its_own_numbering_is_not_counted_as_the_autopilots_loss():
    """The autopilot numbers 0, 1, 2, ...; a forger with its ids sends pairs (position,
    attitude) numbered its own way between them: 500 of each, no genuine packet lost."""
    t = SequenceTracker()
    forged = 100
    for k in range(500):
        t.observe(1, 1, k & 0xFF)
        for _ in range(2):
            t.observe(1, 1, forged & 0xFF)
            forged += 1
    assert t.lost == 0
    # most forged packets are contradicted jumps; the rest fall just behind the genuine number
    # ("late") or happen to carry the number the autopilot's next packet will have
    assert (t.interleaved, t.reordered) == (528, 128)


def test_that_a_real_burst_loss_in_between_is_still_counted():
    t = SequenceTracker()
    for seq in list(range(0, 50)) + list(range(80, 120)):  # 30 lost, then the stream goes on
        t.observe(1, 1, seq)
    assert (t.lost, t.interleaved) == (30, 0)
