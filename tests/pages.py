"""Reading the meshcat pages the playback saves (shared by the playback and import tests)."""


def page_commands(html):
    """The meshcat commands embedded in a static page (base64 msgpack blobs)."""
    import base64
    import re

    import umsgpack

    return [umsgpack.unpackb(base64.b64decode(b)) for b in re.findall(r'base64,([A-Za-z0-9+/=]+)"', html)]
