"""The demo (glider_bringup.demo) runs on a ROS domain of its own: a free one by default
(so two demos on one machine never cross-talk), printed; --domain-id or
$GLIDER_DEMO_DOMAIN_ID forces one."""

import socket

import pytest

from glider_bringup import demo


def test_a_free_domain_is_picked_from_the_seed_skipping_used_ones():
    used = {demo.MIN_DOMAIN + 5, demo.MIN_DOMAIN + 6}
    assert demo.free_domain(5, is_free=lambda d: d not in used) == demo.MIN_DOMAIN + 7
    assert demo.free_domain(0, is_free=lambda d: True) == demo.MIN_DOMAIN
    span = demo.MAX_DOMAIN - demo.MIN_DOMAIN + 1
    assert demo.free_domain(span + 3, is_free=lambda d: True) == demo.MIN_DOMAIN + 3


def test_a_domain_in_use_is_seen_as_used():
    """A participant of domain d binds 7400 + 250 d + 10 (the RTPS port mapping)."""
    domain = demo.MAX_DOMAIN
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        try:
            sock.bind(('0.0.0.0', 7400 + 250 * domain + 10))
        except OSError:
            pytest.skip('that port is taken already')
        assert not demo.domain_free(domain)
        assert demo.free_domain(domain - demo.MIN_DOMAIN) != domain


def test_the_domain_can_be_forced(monkeypatch, tmp_path):
    monkeypatch.delenv(demo.DOMAIN_ENV, raising=False)
    assert demo.parse_args(['--out', str(tmp_path / 'a')]).domain_id is None
    assert demo.parse_args(['--out', str(tmp_path / 'a'), '--domain-id', '42']).domain_id == 42
    monkeypatch.setenv(demo.DOMAIN_ENV, '17')
    assert demo.parse_args(['--out', str(tmp_path / 'a')]).domain_id == 17
    assert demo.parse_args(['--out', str(tmp_path / 'a'), '--domain-id', '3']).domain_id == 3
    for bad_env, argv in (('x', []), ('17', ['--domain-id', '500'])):
        monkeypatch.setenv(demo.DOMAIN_ENV, bad_env)
        with pytest.raises(SystemExit) as exc:
            demo.parse_args(['--out', str(tmp_path / 'b')] + argv)
        assert exc.value.code == 2
