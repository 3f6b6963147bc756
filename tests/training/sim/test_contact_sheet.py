import cv2

from training.sim.contact_sheet import contact_sheet
from training.sim.scene import SceneSummary


def test_contact_sheet_tiles_frames(tmp_path, tiny_scene: SceneSummary) -> None:
    out = contact_sheet(tiny_scene.folder, tmp_path / "sheet.png", tiles=4, columns=2)
    image = cv2.imread(str(out))
    assert image.shape == (2 * 388, 2 * 690, 3)
