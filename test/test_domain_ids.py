"""The suite's domain ids skip a domain some DDS participant on this machine already uses."""

from cyclonedds.domain import DomainParticipant
import domain_ids


def test_a_domain_with_a_participant_is_in_use_and_never_handed_out():
    domain = domain_ids.new_domain()
    assert not domain_ids.in_use(domain)
    participant = DomainParticipant(domain)
    try:
        assert domain_ids.in_use(domain)
        # The worker's whole share once round: every domain but the occupied one comes back.
        handed_out = {domain_ids.new_domain() for _ in range(domain_ids._LAST)}
        assert domain not in handed_out and handed_out
    finally:
        del participant
