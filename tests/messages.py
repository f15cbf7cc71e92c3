"""What a refusal's message must say: the field at fault first, then what is allowed there.

Tests check these two things instead of matching a whole sentence, so a message may be
reworded but cannot stop naming the field or the allowed values."""


def assert_names_field(error: BaseException, field: str, allowed=()) -> None:
    """``error``'s message starts with ``field:`` and names every value in ``allowed``."""
    message = str(error)
    assert message.startswith(f"{field}:"), f"does not start with {field!r}: {message}"
    missing = [str(v) for v in allowed if str(v) not in message.split(":", 1)[1]]
    assert not missing, f"does not name the allowed {missing}: {message}"
