"""Small helpers of the master's messages."""


def with_article(word: str) -> str:
    """The word with its article: 'an input', 'a local'."""
    return f"{'an' if word[:1] in 'aeiou' else 'a'} {word}"
