"""A filter field over a checkable list of names: what a plot shows, chosen by name.

The choice lives in the session (:meth:`~..session.Session.set_selection` under a
``kind`` such as ``"coordinates"`` or ``"muscles"``), so that it is saved with the
session and every view showing that kind follows it.
"""

from __future__ import annotations

from PySide6.QtCore import Qt
from PySide6.QtWidgets import QLineEdit, QListWidget, QListWidgetItem, QVBoxLayout, QWidget

from ..session import Session


class NameChooser(QWidget):
    """Tick names to plot them; type to filter the list.

    Parameters
    ----------
    session : Session
    kind : str
        The session selection this chooser edits.
    what : str
        Plural noun for the placeholder ("coordinates", "muscles").
    """

    def __init__(self, session: Session, kind: str, what: str,
                 parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.session = session
        self.kind = kind
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.setSpacing(4)
        self.filter = QLineEdit()
        self.filter.setObjectName(f"{kind}_filter")
        self.filter.setPlaceholderText(f"Filter {what}...")
        self.filter.setClearButtonEnabled(True)
        self.filter.textChanged.connect(self._on_filter_changed)
        layout.addWidget(self.filter)
        self.list = QListWidget()
        self.list.setObjectName(f"{kind}_list")
        self.list.setToolTip(f"Tick {what} to plot them")
        self.list.itemChanged.connect(self._on_item_changed)
        layout.addWidget(self.list, 1)
        self._follow_session()

    # The session's record of the choice; a subclass keeping it elsewhere overrides these.
    def _follow_session(self) -> None:
        self.session.selection_changed.connect(self._on_selection_changed)

    def _chosen(self) -> tuple:
        return self.session.selection(self.kind) or ()

    def _choose(self, names: list) -> None:
        self.session.set_selection(self.kind, names)

    def _add_item(self, name: str, text: str, checked: bool) -> QListWidgetItem:
        """A checkable row showing ``text`` for ``name``, added to the list."""
        item = QListWidgetItem(text)
        item.setData(Qt.ItemDataRole.UserRole, name)
        item.setFlags(item.flags() | Qt.ItemFlag.ItemIsUserCheckable)
        item.setCheckState(Qt.CheckState.Checked if checked else Qt.CheckState.Unchecked)
        self.list.addItem(item)
        return item

    def set_names(self, names, labels=None) -> None:
        """Offer ``names`` (shown as ``labels`` where given), ticked as the session says."""
        chosen = set(self._chosen())
        self.list.blockSignals(True)
        self.list.clear()
        for index, name in enumerate(names):
            self._add_item(name, labels[index] if labels is not None else name, name in chosen)
        self.list.blockSignals(False)
        self._on_filter_changed(self.filter.text())
        self.scroll_to_chosen()

    def scroll_to_chosen(self) -> None:
        """Bring the first ticked name into view (the list is also the plots' legend)."""
        for row in range(self.list.count()):
            item = self.list.item(row)
            if item.checkState() == Qt.CheckState.Checked and not item.isHidden():
                self.list.scrollToItem(item, QListWidget.ScrollHint.PositionAtTop)
                return

    def set_colors(self, colors: dict) -> None:
        """Show each plotted name in its curve's colour (the plots have no legend: the
        list is the legend); other names in the default colour."""
        from PySide6.QtGui import QBrush, QColor

        default = self.palette().text()
        self.list.blockSignals(True)          # colours are not choices
        for row in range(self.list.count()):
            item = self.list.item(row)
            color = colors.get(item.data(Qt.ItemDataRole.UserRole))
            item.setForeground(QBrush(QColor(color)) if color else default)
            font = item.font()
            font.setBold(color is not None)
            item.setFont(font)
        self.list.blockSignals(False)

    def names(self) -> list[str]:
        return [self.list.item(r).data(Qt.ItemDataRole.UserRole)
                for r in range(self.list.count())]

    def visible_names(self) -> list[str]:
        return [self.list.item(r).data(Qt.ItemDataRole.UserRole)
                for r in range(self.list.count()) if not self.list.item(r).isHidden()]

    def _on_selection_changed(self, kind: str, names: tuple) -> None:
        if kind == self.kind:
            self._tick(names)

    def _tick(self, names) -> None:
        """Tick ``names`` and untick the others, without reporting it as a choice."""
        chosen = set(names)
        self.list.blockSignals(True)
        for row in range(self.list.count()):
            item = self.list.item(row)
            item.setCheckState(Qt.CheckState.Checked
                               if item.data(Qt.ItemDataRole.UserRole) in chosen
                               else Qt.CheckState.Unchecked)
        self.list.blockSignals(False)

    def _on_item_changed(self, item: QListWidgetItem) -> None:
        name = item.data(Qt.ItemDataRole.UserRole)
        current = list(self._chosen())
        if item.checkState() == Qt.CheckState.Checked and name not in current:
            current.append(name)
        elif item.checkState() != Qt.CheckState.Checked and name in current:
            current.remove(name)
        self._choose(current)

    def _on_filter_changed(self, text: str) -> None:
        needle = text.strip().lower()
        for row in range(self.list.count()):
            item = self.list.item(row)
            label = str(item.data(Qt.ItemDataRole.UserRole)).lower()
            item.setHidden(bool(needle) and needle not in label)
