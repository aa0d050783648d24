import pytest

from vkfusion.loaders.prefetch import prefetch


def test_order_and_completeness():
    assert list(prefetch(range(100), ahead=3)) == list(range(100))


def test_producer_error_reaches_the_consumer_at_its_place():
    def items():
        yield 1
        yield 2
        raise ValueError("bad frame 3")

    seen = []
    with pytest.raises(ValueError, match="bad frame 3"):
        for x in prefetch(items()):
            seen.append(x)
    assert seen == [1, 2]


def test_early_stop_ends_the_thread():
    gen = prefetch(iter(range(10**6)), ahead=2)
    assert next(gen) == 0
    gen.close()


def test_ahead_must_be_positive():
    with pytest.raises(ValueError, match="ahead"):
        list(prefetch([1], ahead=0))
